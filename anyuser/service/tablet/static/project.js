// Work-plane points [x_m, y_m] to the pixels of the photo the user drew on: through the robot
// camera's model (anyuser.camera/1: K and T_world_camera, the plane at plane_z_m), or through the
// registration of the user's own photo (H_plane_user maps its pixels to the plane: inverted here).

/** A function plane [x, y] → photo [u, v] (or null behind the camera); null when ungrounded. */
export function planeToPhoto(camera, registration) {
  if (registration && registration.H_plane_user) {
    const Hi = inv3(registration.H_plane_user);
    return ([x, y]) => homog(Hi, x, y);
  }
  if (!camera || !camera.T_world_camera) return null;
  const T = camera.T_world_camera, z0 = camera.plane_z_m || 0;
  // T_camera_world = inverse of the rigid T_world_camera: R^T, -R^T t
  const R = [0, 1, 2].map((i) => [0, 1, 2].map((j) => T[j][i]));
  const tw = [T[0][3], T[1][3], T[2][3]];
  return ([x, y]) => {
    const d = [x - tw[0], y - tw[1], z0 - tw[2]];
    const c = R.map((r) => r[0] * d[0] + r[1] * d[1] + r[2] * d[2]);
    if (c[2] <= 1e-9) return null;
    return [camera.fx * c[0] / c[2] + camera.cx, camera.fy * c[1] / c[2] + camera.cy];
  };
}

function homog(H, x, y) {
  const w = H[2][0] * x + H[2][1] * y + H[2][2];
  if (Math.abs(w) <= 1e-12) return null;
  return [(H[0][0] * x + H[0][1] * y + H[0][2]) / w, (H[1][0] * x + H[1][1] * y + H[1][2]) / w];
}

function inv3(m) {
  const [[a, b, c], [d, e, f], [g, h, i]] = m;
  const A = e * i - f * h, B = -(d * i - f * g), C = d * h - e * g;
  const det = a * A + b * B + c * C;
  return [[A / det, -(b * i - c * h) / det, (b * f - c * e) / det],
          [B / det, (a * i - c * g) / det, -(a * f - c * d) / det],
          [C / det, -(a * h - b * g) / det, (a * e - b * d) / det]];
}
