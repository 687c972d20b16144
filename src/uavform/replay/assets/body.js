/* uavform replay page: each UAV's body orientation, for a vehicle with an attitude.
 *
 * Input: the "body" entry of the page data — "attitude", the roll, pitch and yaw of every
 * shown UAV per frame (Z-Y-X Euler angles, rad; float32, frame first, then UAV, then angle),
 * decoded by the caller, and "arm", half the length of an arm of the glyph, m. Output: the
 * body axes b1 (forward arm), b2 (left arm), b3 (thrust axis), the columns of
 * R = Rz(yaw) Ry(pitch) Rx(roll); the tilt acos(cos roll cos pitch); and the glyph of a
 * UAV as null-separated line segments: its arms p ± arm b1 and p ± arm b2 and its thrust
 * axis p → p + 1.5 arm b3 (p its position, m). A point-mass run has no "body" entry and the
 * page never calls this.
 */
const uavformBody = (() => {
  "use strict";

  const AXIS_COLOR = "#3a3a3a"; // the thrust axis; the arms take the UAV's colour
  const AXIS_LENGTH = 1.5; // the thrust axis, in arms

  // angles: Float32Array (F, S, 3) rad; S shown UAVs; arm m.
  const of = (angles, S, arm) => {
    const at = (f, s) => (f * S + s) * 3;
    // [b1, b2, b3] at frame f of UAV s, or null where an angle is not finite.
    const axes = (f, s) => {
      const k = at(f, s);
      if (![0, 1, 2].every((a) => Number.isFinite(angles[k + a]))) return null;
      const cr = Math.cos(angles[k]); const sr = Math.sin(angles[k]);
      const cp = Math.cos(angles[k + 1]); const sp = Math.sin(angles[k + 1]);
      const cy = Math.cos(angles[k + 2]); const sy = Math.sin(angles[k + 2]);
      return [
        [cy * cp, sy * cp, -sp],
        [cy * sp * sr - sy * cr, sy * sp * sr + cy * cr, cp * sr],
        [cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr],
      ];
    };
    // acos(cos roll cos pitch) in degrees (NaN where an angle is not finite).
    const tilt = (f, s) => {
      const k = at(f, s);
      const c = Math.cos(angles[k]) * Math.cos(angles[k + 1]);
      return (Math.acos(Math.min(1, Math.max(-1, c))) * 180) / Math.PI;
    };
    // The largest tilt at frame f, deg, and the shown UAV's index s (-1: none finite).
    const maxTilt = (f) => {
      let worst = -1; let which = -1;
      for (let s = 0; s < S; s++) {
        const t = tilt(f, s);
        if (t > worst) { worst = t; which = s; }
      }
      return [worst, which];
    };
    // The glyphs of `members` at frame f, positions P (F, S, 3) m: the arms' segments into
    // `arms`, the thrust axes' into `axis` ([x, y, z] lists, may be the same lists);
    // `colors`, when given, gets one colour per vertex (arms: uavColors[s]).
    const glyphs = (f, members, P, arms, axis, colors, uavColors) => {
      for (const s of members) {
        const R = axes(f, s);
        if (R === null) continue;
        const k = at(f, s);
        const seg = (out, b, from, to) => {
          for (let a = 0; a < 3; a++) {
            out[a].push(P[k + a] + from * b[a], P[k + a] + to * b[a], null);
          }
        };
        seg(arms, R[0], -arm, arm);
        seg(arms, R[1], -arm, arm);
        seg(axis, R[2], 0, AXIS_LENGTH * arm);
        if (colors) {
          for (let n = 0; n < 6; n++) colors.push(uavColors[s]);
          for (let n = 0; n < 3; n++) colors.push(AXIS_COLOR);
        }
      }
    };
    // The 3-D view's one line trace at frame f: every shown UAV's glyph, coloured per vertex.
    const lines3d = (f, P, uavColors) => {
      const g = [[], [], []]; const color = [];
      glyphs(f, Array.from({ length: S }, (_, s) => s), P, g, g, color, uavColors);
      return { x: g[0], y: g[1], z: g[2], color };
    };
    // The top view's traces at frame f, [x, y] each: the arms of each group of shown UAVs
    // (one trace per colour), then every thrust axis (one trace).
    const linesTop = (f, P, groups) => {
      const axis = [[], [], []];
      const out = groups.map((members) => {
        const arms = [[], [], []];
        glyphs(f, members, P, arms, axis);
        return [arms[0], arms[1]];
      });
      return [...out, [axis[0], axis[1]]];
    };
    return { arm, axes, tilt, maxTilt, glyphs, lines3d, linesTop };
  };

  return { AXIS_COLOR, AXIS_LENGTH, of };
})();
