"""One task's picture for the expert's rating: the photo drawn on, three times side by side: the
sketch as drawn, the plan (segments in their macro's colour, keep-outs red), the executed path."""

from __future__ import annotations

from pathlib import Path
from typing import Any

PANEL_W = 480  # px per panel: enough to judge the geometry, small enough for a page of them


def sheet_picture(rec: dict[str, Any], root: Path, out: Path) -> None:
    """Write the three panels of one study record to ``out`` (PNG)."""
    from PIL import Image, ImageDraw

    from anyuser.viz import macro_color
    from anyuser.viz.plots import NO_GO

    w, h = rec.get("photo_size") or (640, 480)
    if rec.get("photo") and (root / rec["photo"]).is_file():
        photo = Image.open(root / rec["photo"]).convert("RGB").resize((int(w), int(h)))
    else:  # (a record without its photo: the geometry on grey)
        photo = Image.new("RGB", (int(w), int(h)), (90, 90, 90))
    k = PANEL_W / photo.width
    base = photo.resize((PANEL_W, max(1, round(photo.height * k))))
    lw = max(2, round(4 * PANEL_W / 640))

    def scaled(pts: Any) -> list[tuple[float, float]]:
        return [(float(u) * k, float(v) * k) for u, v in pts]

    panels = []
    for kind in ("sketch", "plan", "executed"):
        im = base.copy()
        d = ImageDraw.Draw(im)
        if kind == "sketch":
            for s in rec.get("strokes", []):
                if len(s) > 1:
                    d.line(scaled(s), fill=(253, 203, 110), width=lw, joint="curve")
        elif kind == "plan":
            for poly in rec.get("keepouts_px", []):
                if len(poly) > 2:
                    d.polygon(scaled(poly), outline=NO_GO, width=lw)
            segs = rec.get("segments") or []
            fill = Image.new("RGBA", im.size, (0, 0, 0, 0))
            fd = ImageDraw.Draw(fill)
            for i, pts in enumerate(rec.get("plan_px", [])):
                macro = segs[i]["macro"] if i < len(segs) and segs[i].get("macro") else "forward"
                if len(pts) > 2 and macro == "cover_area":  # an area: filled, as the page shows it
                    fd.polygon(scaled(pts), fill=(*macro_color("cover_area"), 70))
                if len(pts) > 1:
                    d.line(scaled(pts), fill=macro_color(str(macro)), width=lw, joint="curve")
            im.paste(Image.alpha_composite(im.convert("RGBA"), fill).convert("RGB"))
        else:
            pts = rec.get("executed_px", [])
            if len(pts) > 1:
                d.line(scaled(pts), fill=(0, 0, 0), width=lw + 2, joint="curve")
                d.line(scaled(pts), fill=(255, 255, 255), width=lw, joint="curve")
        d.text((6, 6), kind, fill=(255, 255, 255))
        panels.append(im)
    sheet = Image.new("RGB", (PANEL_W * 3 + 16, base.height), (20, 20, 20))
    for i, im in enumerate(panels):
        sheet.paste(im, (i * (PANEL_W + 8), 0))
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out)
