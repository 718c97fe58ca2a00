"""The learned policy: the AnyUser network deciding one macro per segment from (I, S, L, P_t).

``begin(task)`` encodes the photo (φ_V) and the text channel (φ_L: L_0 and the words) once;
``decide`` runs φ_S, the fusion and π_HL for one segment with what the robot perceives.
The network's vocabulary is the checkpoint's; a token it would choose that no installed macro
plugin registers was refused when the checkpoint loaded (``checkpoint_mismatch``).

Options: ``checkpoint`` (default: the checkpoint shipped in the package, see
:data:`DEFAULT_CHECKPOINT`), ``device`` (``cpu``/``cuda``), ``prompt`` (``zero``, the
default, or ``one``: L_0 with one worked example; the network trains on both), ``ablate``
(``image``, ``sketch`` or ``language``: the paper's ablations, as ``anyuser model eval
--ablate`` runs them: a constant grey photo, no sketch input, L_0 without the words).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from anyuser.errors import ValidationError, require
from anyuser.policy.base import Decision, DecisionContext, Task, TaskPolicy
from anyuser.sketch import Segment

log = logging.getLogger(__name__)
DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "model" / "checkpoints" / "default.pt"


class LearnedPolicy:
    """Loads a checkpoint and its encoders once (the process caches the policy)."""

    name = "learned"

    def __init__(self, checkpoint: str | None = None, device: str = "cpu", prompt: str = "zero",
                 ablate: str | None = None):

        require("torch", extra="learned", what="the learned policy", field="policy")
        from anyuser.model import checkpoint as ckpt
        from anyuser.model.net import AnyUserNet, NetConfig
        from anyuser.model.runtime import build_encoders

        path = Path(checkpoint) if checkpoint else DEFAULT_CHECKPOINT
        if not checkpoint and not path.is_file():
            raise ValidationError(f"no default checkpoint at {path}: train one (anyuser model train) and "
                                  "pass --policy-option checkpoint=FILE", code="checkpoint_invalid",
                                  field="checkpoint")
        if prompt not in ("zero", "one"):
            raise ValidationError(f"prompt must be zero or one, not {prompt!r}", code="invalid_value",
                                  field="prompt")
        if ablate not in (None, "", "image", "sketch", "language"):
            raise ValidationError(f"ablate must be image, sketch or language, not {ablate!r}",
                                  code="invalid_value", field="ablate")
        ck = ckpt.load(path)
        self.path, self.device, self.prompt, self.ablate = path, device, f"{prompt}_shot", ablate or None
        spec = {k: {"name": r["name"], "options": dict(r.get("options", {}))}
                for k, r in ck["encoders"].items()}
        for s in spec.values():  # a weights file of the machine it was trained on: the installed ones
            w = s["options"].get("weights")
            if w and not Path(w).is_file():
                s["options"].pop("weights")  # (their weights_digest is checked below)
        enc = build_encoders(spec, device)
        for kind, rec in ck["encoders"].items():
            ckpt.check_weights(rec, enc[kind], path)
        cfg = ck["net_config"]
        self.cfg = NetConfig(**{**cfg, "vocab": tuple(cfg["vocab"])})
        self.net = AnyUserNet(self.cfg, enc["sketch"]).to(device)
        try:
            self.net.load_state_dict(ck["state_dict"])
        except RuntimeError as exc:
            raise ValidationError(f"{path}: the weights do not fit the network: {exc}"[:400],
                                  code="checkpoint_invalid", field="checkpoint") from None
        self.net.eval()
        self.vision, self.text = enc["vision"], enc["text"]
        log.info("learned policy from %s", path)

    def begin(self, task: Task) -> TaskPolicy:
        """Encode the photo and the words once for this job."""
        return _Bound(self, task)


class _Bound:
    """One task: the photo and the words encoded once; every segment decided in one batched
    pass per perception state (η = 0 at plan time; η = 1 with a clear way ahead, the common
    case while driving); another observation (an obstacle, a measured clearance) is one more
    pass with it on that segment (the segments see each other, so all of them take part)."""

    def __init__(self, policy: LearnedPolicy, task: Task):
        import torch

        from anyuser.model.inputs import area_grid, live_segments, prompt_vector, segment_arrays, text_of

        self.p, self.task = policy, task
        from anyuser.plugins import get_catalog

        # the discrete angle of each path token the network answers in (its base vocabulary)
        self._angles = {t: d for t, d in get_catalog().turns("base").items() if t in policy.cfg.vocab}
        dev = policy.device
        with torch.inference_mode():
            img = None if policy.ablate == "image" else task.image
            if img is None:  # no photo: what the network saw for "no image" in its ablation
                x = torch.full((1, 3, 224, 224), 0.5, device=dev)
            else:
                x = torch.from_numpy(np.array(img[..., :3], np.float32)).to(dev)
                x = x.permute(2, 0, 1)[None] / 255.0
                x = torch.nn.functional.interpolate(x, size=(224, 224), mode="bilinear", align_corners=False)
            self.cls, self.patches = policy.vision(x)
            prompt, words = text_of(None if policy.ablate == "language" else task.text, policy.prompt)
            p = prompt_vector(policy.text, prompt)
            w = policy.text.encode([words])[0] if words else torch.zeros_like(p)
            self.text = torch.cat([p, w])[None]
        seg = task.segmentation
        self.index = {s.index: j for j, s in enumerate(seg.segments)}
        segs = live_segments(seg)
        plane_z = float(getattr(task.grounding, "plane_z_m", 0.0)) if task.grounding is not None else 0.0
        self.points, self.geometry, self.ends = segment_arrays(segs, seg.width, seg.height, plane_z)
        self.area = torch.from_numpy(area_grid(segs, seg.width, seg.height, policy.cfg.grid))[None].to(dev)
        if policy.ablate == "sketch":  # (I, L) only: the segments are still there, their shapes are not
            for a in (self.points, self.geometry, self.ends):
                a[...] = 0.0
            self.area.zero_()
        self._probs: dict[bool, Any] = {}
        self._encoded: dict[str, Any] | None = None
        self._constraint: dict[str, Any] = {"class": "none", "confidence": 1.0, "keepouts_px": []}
        if seg.segments:
            out = self._run(eta=0.0)
            self._probs[False] = out["probs"]
            self._constraint = self._ground(seg, out)

    def _run(self, *, eta: float, at: int | None = None, perception: np.ndarray | None = None
             ) -> dict[str, Any]:
        """All segments with perception ``eta``; ``perception`` observed on segment ``at``.
        The part of the network that does not read P_t runs once per task (the first call)."""
        import torch

        from anyuser.model.net import PERCEPTION_DIM

        dev, m = self.p.device, len(self.points)

        def t(a: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(np.ascontiguousarray(a)).to(dev)[None]

        perc = np.zeros((m, PERCEPTION_DIM), np.float32)
        if perception is not None and at is not None:
            perc[at] = perception
        with torch.inference_mode():
            if self._encoded is None:
                self._encoded = self.p.net.encode({
                    "cls": self.cls, "patches": self.patches, "text": self.text, "points": t(self.points),
                    "geometry": t(self.geometry), "ends": t(self.ends), "area": self.area,
                    "seg_mask": torch.ones(1, m, dtype=torch.bool, device=dev)})
            enc = self._encoded
            logits = self.p.net.decide(enc, torch.full((1, m), eta, device=dev), t(perc))
            return {"probs": torch.softmax(logits[0], dim=-1).cpu().numpy(),
                    "constraint": torch.softmax(enc["constraint"][0], dim=-1).cpu().numpy(),
                    "mask": torch.sigmoid(enc["mask"][0]).cpu().numpy()}

    def _ground(self, seg: Any, out: dict[str, Any]) -> dict[str, Any]:
        """The words' constraint: its class and, for avoid / half, the patch cells to keep out
        of (avoid: the grounded region, as rectangles of cells; half: the other half of each
        drawn area), as image polygons without holes."""
        from anyuser.model.net import CONSTRAINTS

        prob = out["constraint"]
        k = int(prob.argmax())
        cls = CONSTRAINTS[k]
        g = self.p.cfg.grid
        cells = out["mask"].reshape(g, g) > 0.5
        conf = round(float(prob[k]), 4)
        if cls == "half":
            from anyuser.policy.sides import kept_side

            rings, grounded = _other_halves(seg, out["mask"].reshape(g, g), kept_side(self.task.text))
            return {"class": cls, "confidence": conf, "grounded": grounded, "keepouts_px": rings}
        if cls != "avoid":
            cells = np.zeros_like(cells)
        sw, sh = seg.width / g, seg.height / g
        rings = [[[j0 * sw, i0 * sh], [j1 * sw, i0 * sh], [j1 * sw, i1 * sh], [j0 * sw, i1 * sh]]
                 for i0, i1, j0, j1 in cell_rectangles(cells)]
        return {"class": cls, "confidence": conf, "grounded": True,
                "keepouts_px": [np.round(np.asarray(r, float), 1).tolist() for r in rings]}

    def constraint(self) -> dict[str, Any]:
        return self._constraint

    def decide(self, segment: Segment, context: DecisionContext) -> Decision:
        from anyuser.model.net import PERCEPTION_DIM

        j = self.index.get(segment.index)
        if j is None:  # a remainder of a segment (after an obstacle): decided as the segment it comes from
            j = min(self.index.values(), key=lambda k: abs(k - segment.index))
        c = context.clearance_m
        # P_t is gated in while a route meets an obstacle (the network learnt it on routes); an
        # area's obstacles are its coverage plan's to go around: asked with what a robot saw
        # beside a drawn area, the network answered check_under for it (5 SAPIEN tasks of 200)
        clear = (not context.obstacle_ahead and c is None) or segment.is_area
        if not context.perception or clear:
            key = bool(context.perception)
            if key not in self._probs:  # η = 1, nothing ahead: once for all segments
                self._probs[key] = self._run(eta=1.0)["probs"]
            prob = self._probs[key][j]
        else:
            perc = np.array([float(context.obstacle_ahead), float(c is not None),
                             0.0 if c is None else c / max(context.h_clearance_m, 1e-6),
                             float(c is not None and c < context.h_clearance_m)], np.float32)
            assert len(perc) == PERCEPTION_DIM
            # P_t gated in (η = 1) while an obstacle is handled: the network decides with it (the
            # paper's gated late fusion); rule R4 is the rules policy's, never laid over this
            prob = self._run(eta=1.0, at=j, perception=perc)["probs"][j]
        return self._answer(prob, "learned", f"the AnyUser network ({self.p.path.name})")

    def _answer(self, prob: np.ndarray, rule: str, reason: str) -> Decision:
        """The network's answer in the job's action set. In the paper's base set: its most
        likely token. In another resolution a path answer becomes the heading change the
        network expects (its path tokens' angles weighted by their probabilities), answered
        as the set's nearest turn, or as the regressed yaw itself; the network was trained
        on the base set only, so this is how its belief carries over (docs/benchmark.md)."""
        vocab = self.p.cfg.vocab
        k = int(prob.argmax())
        a = self.task.actions
        if a is None or a.name == "base" or vocab[k] not in self._angles:
            return Decision(vocab[k], float(prob[k]), rule, reason)
        idx = [i for i, t in enumerate(vocab) if t in self._angles]
        w = prob[idx] / max(float(prob[idx].sum()), 1e-9)
        expected = float(sum(wi * self._angles[vocab[i]] for wi, i in zip(w, idx, strict=True)))
        token, deg = a.nearest(expected)
        return Decision(token, a.confidence(expected), rule, f"{reason}; expected heading change "
                        f"{expected:.1f}° in the {a.name} set", deg if token == a.regressed else None)


def cell_rectangles(cells: np.ndarray) -> list[tuple[int, int, int, int]]:
    """A boolean grid as axis-aligned rectangles ``(row0, row1, col0, col1)`` (ends exclusive)
    that tile its true cells exactly: each row's runs, grown down over rows with the same run."""
    open_: dict[tuple[int, int], int] = {}  # run (col0, col1) -> the row it started on
    out: list[tuple[int, int, int, int]] = []
    rows = len(cells)
    for i in range(rows + 1):
        runs: set[tuple[int, int]] = set()
        if i < rows:
            j, n = 0, len(cells[i])
            while j < n:
                if cells[i][j]:
                    j0 = j
                    while j < n and cells[i][j]:
                        j += 1
                    runs.add((j0, j))
                else:
                    j += 1
        for run in [r for r in open_ if r not in runs]:
            out.append((open_.pop(run), i, *run))
        for run in runs - set(open_):
            open_[run] = i
    return out


def _other_halves(seg: Any, mask: np.ndarray, side: str | None = None,
                  ) -> tuple[list[list[list[float]]], bool]:
    """"Only the left half", decoded onto what the words can mean: of each drawn area's four
    halves as the user sees it (left / right of its centroid's column, above / below its row),
    the one the words name (``side``, :func:`anyuser.policy.sides.kept_side`) or else the one
    the network's mask favours is kept and the opposite half kept out. (The mask's cells alone,
    thresholded, keep a ragged patch: most of the half the user meant would go uncleaned; and
    the mask does not tell the halves apart, see :mod:`anyuser.policy.sides`.) A mask that
    keeps no cell of an area at all is a grounding that failed: that area gets no keep-out
    (``grounded`` false) rather than all of it."""
    import shapely

    from anyuser.policy.sides import OPPOSITE

    g = mask.shape[0]
    w, h = seg.width, seg.height
    centres = shapely.points(np.stack(np.meshgrid((np.arange(g) + 0.5) * w / g,
                                                  (np.arange(g) + 0.5) * h / g), -1).reshape(-1, 2))
    flat = mask.ravel()
    rings: list[list[list[float]]] = []
    grounded = True
    for s in seg.segments:
        if not s.is_area or len(s.points) < 3:
            continue
        area = shapely.Polygon(np.asarray(s.points, float)).buffer(0)
        if area.is_empty:
            continue
        inside = shapely.contains(area, centres)
        if side not in OPPOSITE and not (flat[inside] > 0.5).any():
            grounded = False  # no side in the words, and the mask says nothing of this area
            continue
        c = area.centroid
        halves = {"left": shapely.box(-1, -1, c.x, h + 1), "right": shapely.box(c.x, -1, w + 1, h + 1),
                  "top": shapely.box(-1, -1, w + 1, c.y), "bottom": shapely.box(-1, c.y, w + 1, h + 1)}
        def score(name: str, halves: Any = halves, inside: Any = inside) -> float:
            sel = inside & shapely.contains(halves[name], centres)
            return float(flat[sel].mean()) if sel.any() else 0.0

        kept = side if side in halves else max(halves, key=score)
        out = area.intersection(halves[OPPOSITE[kept]])
        for p in getattr(out, "geoms", [out]):
            if p.geom_type == "Polygon" and not p.is_empty:
                rings.append(np.round(np.asarray(p.exterior.coords)[:-1], 1).tolist())
    return rings, grounded
