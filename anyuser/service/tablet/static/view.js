// Pinch-zoom and pan of the photo with two fingers (one finger draws): the photo and the ink
// canvas move together under a CSS transform, so a pointer maps to photo pixels through the
// canvas's on-screen box whatever the zoom.
const MAX_ZOOM = 6;

export class PhotoView {
  constructor(stage, view, onChange) {
    this.stage = stage; this.view = view; this.onChange = onChange;
    this.k = 1; this.tx = 0; this.ty = 0; this.gesture = null;
  }

  get zoomed() { return this.k > 1.001; }

  reset() { this.k = 1; this.tx = 0; this.ty = 0; this.apply(); }

  /** Two fingers down at screen points a and b: the gesture starts. */
  start(a, b) {
    const r = this.stage.getBoundingClientRect();
    const mid = [(a[0] + b[0]) / 2 - r.left, (a[1] + b[1]) / 2 - r.top];
    this.gesture = { d0: Math.hypot(a[0] - b[0], a[1] - b[1]) || 1, k0: this.k,
                     // the stage point under the fingers' midpoint, in unzoomed coordinates
                     p: [(mid[0] - this.tx) / this.k, (mid[1] - this.ty) / this.k] };
  }

  /** The fingers moved: zoom by their spread, pan by their midpoint. */
  move(a, b) {
    const g = this.gesture;
    if (!g) return;
    const r = this.stage.getBoundingClientRect();
    const mid = [(a[0] + b[0]) / 2 - r.left, (a[1] + b[1]) / 2 - r.top];
    this.k = Math.min(MAX_ZOOM, Math.max(1, g.k0 * Math.hypot(a[0] - b[0], a[1] - b[1]) / g.d0));
    this.tx = mid[0] - g.p[0] * this.k; this.ty = mid[1] - g.p[1] * this.k;
    this.apply();
  }

  end() { this.gesture = null; }

  apply() {
    // the photo always covers the stage it fills unzoomed: no panning it out of sight
    const w = this.stage.clientWidth, h = this.stage.clientHeight;
    this.tx = Math.min(0, Math.max(w - w * this.k, this.tx));
    this.ty = Math.min(0, Math.max(h - h * this.k, this.ty));
    this.view.style.transform = this.zoomed ? `translate(${this.tx}px, ${this.ty}px) scale(${this.k})` : "";
    this.onChange && this.onChange(this);
  }
}
