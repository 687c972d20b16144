/* uavform replay page: the obstacles of every shape, to scale, for plotly.js.
 *
 * Input: the "obstacles" list of the page data — per obstacle its shape name, its parts
 * [kind, cx, cy, cz, r, a, w, h, ux, uy] at t = 0 (kind 0: a sphere of radius r; 1: a prism,
 * a core rectangle of half length a along u and half width w, rounded by r, over cz ± h; see
 * docs/model.md, "Obstacle shapes") and, when it moves, its velocity (m/s): it stands at
 * c(t) = c(0) + v t. Output: mesh3d traces for the 3-D view, layout shapes for the top view,
 * and for a time t the restyle / relayout values that move the moving ones. The same
 * geometry as uavform/figures/outlines.py.
 */
const uavformObstacles = (() => {
  "use strict";

  const parse = (list) => list.map((o) => ({
    shape: o.shape,
    v: o.velocity || [0, 0, 0],
    moving: Boolean(o.velocity),
    parts: o.parts.map(([kind, cx, cy, cz, r, a, w, h, ux, uy]) => (kind === 0
      ? { sphere: true, c: [cx, cy, cz], r, a: 0, w: 0, h: r, u: [1, 0] }
      : { sphere: false, c: [cx, cy, cz], r, a, w, h, u: [ux, uy] })),
  }));

  // The horizontal footprint of a part: a counter-clockwise polygon [[x, y], ...] (m).
  const footprint = (p, arc) => {
    const local = [];
    [[1, 1], [-1, 1], [-1, -1], [1, -1]].forEach(([sx, sy], q) => {
      if (p.r === 0) {
        local.push([sx * p.a, sy * p.w]);
        return;
      }
      for (let n = 0; n <= arc; n++) {
        const th = ((q + n / arc) * Math.PI) / 2;
        local.push([sx * p.a + p.r * Math.cos(th), sy * p.w + p.r * Math.sin(th)]);
      }
    });
    const eps = 1e-12 * Math.max(p.a + p.w + p.r, 1);
    const kept = local.filter((q, n) => {
      const b = local[(n + local.length - 1) % local.length];
      return Math.hypot(q[0] - b[0], q[1] - b[1]) > eps;
    });
    const [ux, uy] = p.u;
    return (kept.length ? kept : local.slice(0, 1))
      .map(([x, y]) => [p.c[0] + x * ux - y * uy, p.c[1] + x * uy + y * ux]);
  };

  // Signed horizontal distance (m, negative inside) of (x, y) to a part's footprint.
  const flatDistance = (p, x, y) => {
    const dx = x - p.c[0];
    const dy = y - p.c[1];
    const qx = Math.abs(dx * p.u[0] + dy * p.u[1]) - p.a;
    const qy = Math.abs(dy * p.u[0] - dx * p.u[1]) - p.w;
    return Math.hypot(Math.max(qx, 0), Math.max(qy, 0)) + Math.min(Math.max(qx, qy), 0) - p.r;
  };

  // The boundary of the union of an obstacle's footprints: the stretches of each polygon not
  // inside another part, cut where they cross into one (by bisection). As outlines.py.
  const outlinePieces = (o, arc) => {
    const pieces = [];
    o.parts.forEach((p, k) => {
      const poly = footprint(p, arc);
      // inside another part, or on an earlier one's boundary: a shared arc is drawn once
      const hidden = ([x, y]) => o.parts.some((q, n) => n !== k && flatDistance(q, x, y)
        < (n < k ? 1 : -1) * 1e-9 * Math.max(1, Math.abs(x), Math.abs(y)));
      const h = poly.map(hidden);
      if (h.every(Boolean)) return;
      if (!h.some(Boolean)) {
        pieces.push([...poly, poly[0]]);
        return;
      }
      const cross = (a, b) => { // a outside, b hidden: where the edge enters
        let lo = 0;
        let hi = 1;
        for (let n = 0; n < 32; n++) {
          const m = (lo + hi) / 2;
          if (hidden([a[0] + m * (b[0] - a[0]), a[1] + m * (b[1] - a[1])])) hi = m; else lo = m;
        }
        return [a[0] + lo * (b[0] - a[0]), a[1] + lo * (b[1] - a[1])];
      };
      const n = poly.length;
      const start = h.indexOf(true);
      let run = null;
      for (let s = 0; s < n; s++) {
        const ia = (start + s) % n;
        const ib = (start + s + 1) % n;
        if (h[ia] && !h[ib]) run = [cross(poly[ib], poly[ia]), poly[ib]];
        else if (!h[ia] && !h[ib]) run.push(poly[ib]);
        else if (!h[ia] && h[ib]) {
          run.push(cross(poly[ia], poly[ib]));
          pieces.push(run);
          run = null;
        }
      }
    });
    return pieces;
  };

  // -- 3-D: one mesh trace per group (at rest / moving × round / flat-shaded) ------------------
  const addSphere = (m, p, nu) => {
    const nv = Math.max(4, Math.round(nu / 2));
    const base = m.x.length;
    for (let v = 0; v <= nv; v++) {
      const th = (Math.PI * v) / nv;
      for (let u = 0; u < nu; u++) {
        const ph = (2 * Math.PI * u) / nu;
        m.x.push(p.c[0] + p.r * Math.sin(th) * Math.cos(ph));
        m.y.push(p.c[1] + p.r * Math.sin(th) * Math.sin(ph));
        m.z.push(p.c[2] + p.r * Math.cos(th));
      }
    }
    for (let v = 0; v < nv; v++) {
      for (let u = 0; u < nu; u++) {
        const a = base + v * nu + u;
        const b = base + v * nu + ((u + 1) % nu);
        m.i.push(a, a); m.j.push(a + nu, b + nu); m.k.push(b + nu, b); // one winding
      }
    }
  };
  const addPrism = (m, p, nu) => {
    const ring = footprint(p, Math.max(1, Math.floor(nu / 4)));
    const n = ring.length;
    const base = m.x.length;
    for (const z of [p.c[2] - p.h, p.c[2] + p.h]) {
      for (const [x, y] of ring) { m.x.push(x); m.y.push(y); m.z.push(z); }
    }
    m.x.push(p.c[0], p.c[0]); m.y.push(p.c[1], p.c[1]); m.z.push(p.c[2] - p.h, p.c[2] + p.h);
    const bottom = base + 2 * n;
    for (let s = 0; s < n; s++) {
      const a = base + s;
      const b = base + ((s + 1) % n);
      m.i.push(a, a, bottom, bottom + 1); m.j.push(b, b + n, b, a + n);
      m.k.push(b + n, a + n, a, b + n);
    }
  };
  const meshes = (obs, C) => {
    const groups = [false, true].flatMap((moving) => [true, false].map((round) => ({
      moving, round, x: [], y: [], z: [], i: [], j: [], k: [], vx: [], vy: [], vz: [] })));
    const count = obs.reduce((s, o) => s + o.parts.length, 0);
    // About 30,000 vertices in all: round shapes for a few obstacles, coarser for a forest.
    const nu = Math.max(8, Math.min(24, Math.floor(Math.sqrt(60000 / Math.max(count, 1)))));
    for (const o of obs) {
      for (const p of o.parts) {
        const m = groups.find((g) => g.moving === o.moving && g.round === p.sphere);
        const before = m.x.length;
        if (p.sphere) addSphere(m, p, nu); else addPrism(m, p, nu);
        for (let n = before; n < m.x.length; n++) { m.vx.push(o.v[0]); m.vy.push(o.v[1]); m.vz.push(o.v[2]); }
      }
    }
    return groups.filter((g) => g.x.length).map((g) => ({
      moving: g.moving, base: { x: g.x, y: g.y, z: g.z }, velocity: [g.vx, g.vy, g.vz],
      trace: {
        type: "mesh3d", x: g.x.slice(), y: g.y.slice(), z: g.z.slice(), i: g.i, j: g.j, k: g.k,
        color: C.obstacle_face, opacity: 0.45, flatshading: !g.round, hoverinfo: "skip",
        name: g.moving ? "moving obstacles" : "obstacles",
        lighting: { ambient: 0.55, diffuse: 0.7, specular: 0.1 },
      },
    }));
  };
  // The vertices of a moving mesh at time t (s): base + v t.
  const meshAt = (mesh, t) => ["x", "y", "z"].map(
    (key, a) => mesh.base[key].map((c, n) => c + mesh.velocity[a][n] * t));

  // -- top view: layout shapes ------------------------------------------------------------------
  const pathOf = (polys, close, dx, dy) => polys.map((poly) => poly.map(([x, y], n) =>
    `${n ? "L" : "M"}${(x + dx).toFixed(3)},${(y + dy).toFixed(3)}`).join("")
    + (close ? "Z" : "")).join("");
  const topShapes = (obs, C) => {
    const shapes = [];
    const movers = []; // [shape index, obstacle, how to place it at a shift]
    const style = { xref: "x", yref: "y", fillcolor: C.obstacle_face, opacity: 0.6,
      line: { color: C.obstacle_edge, width: 1 }, layer: "below" };
    obs.forEach((o, n) => {
      const add = (shape, place) => {
        if (o.moving) movers.push([shapes.length, o, place]);
        shapes.push({ ...style, name: `obstacle ${n}`, ...shape, ...place(0, 0) });
      };
      const p = o.parts[0];
      if (o.parts.length === 1 && p.a === 0 && p.w === 0) { // a sphere or a cylinder: a circle
        add({ type: "circle" }, (dx, dy) => ({ x0: p.c[0] - p.r + dx, x1: p.c[0] + p.r + dx,
          y0: p.c[1] - p.r + dy, y1: p.c[1] + p.r + dy }));
        return;
      }
      const polys = o.parts.map((q) => footprint(q, 8));
      if (o.parts.length === 1) { // a box: its rotated rectangle
        add({ type: "path" }, (dx, dy) => ({ path: pathOf(polys, true, dx, dy) }));
        return;
      }
      // A wall: its capsules filled as one (nonzero rule: the union, painted once) and the
      // outline of the union drawn on its own.
      add({ type: "path", fillrule: "nonzero", line: { width: 0 } },
        (dx, dy) => ({ path: pathOf(polys, true, dx, dy) }));
      const pieces = outlinePieces(o, 8);
      add({ type: "path", fillcolor: "rgba(0,0,0,0)", name: `obstacle ${n} outline` },
        (dx, dy) => ({ path: pathOf(pieces, false, dx, dy) }));
    });
    // The relayout values that put every moving obstacle where it is at time t (s).
    const at = (t) => {
      const out = {};
      for (const [s, o, place] of movers) {
        for (const [key, value] of Object.entries(place(o.v[0] * t, o.v[1] * t))) {
          out[`shapes[${s}].${key}`] = value;
        }
      }
      return out;
    };
    return { shapes, at, moving: movers.length > 0 };
  };

  return { parse, footprint, flatDistance, outlinePieces, meshes, meshAt, topShapes };
})();
