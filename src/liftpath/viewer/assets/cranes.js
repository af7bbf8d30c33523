// Crane parts as VA-OBBs and plan sampling: a line-by-line port of liftpath.crane.parts.crane_boxes
// and liftpath.liftplan.sample_track. A box is [cx, cy, cz, hx, hy, hz, yaw] (metres, radians).
// The browser test checks these boxes against Python's at every time stamp of a plan.

export const PART_NAMES = ["mast", "jib", "counter_jib", "trolley", "rope", "hook", "load"];

// crane: {base: [x, y], jib_z, jib_length, counter_jib_length, geometry: {...}} (site view)
// q: [slew rad, trolley m, hook depth m]; loadSize: [L, W, H] (zeros where none)
export function craneBoxes(crane, q, loadSize, ropeHalf, hookHalf) {
  const [phi, r, h] = q;
  const [bx, by] = crane.base;
  const zj = crane.jib_z;
  const g = crane.geometry;
  const c = Math.cos(phi);
  const s = Math.sin(phi);
  const depth = g.jib_depth;
  const jibW = g.jib_width;
  const drop = g.counterweight_drop;
  const trolleyH = g.trolley_height;
  const hookH = g.hook_block_height;
  const rigging = g.rigging_height;
  const halfMast = 0.5 * g.mast_width;
  const zHook = zj - h;
  const ropeTop = zj - trolleyH;
  const ropeBottom = zHook + hookH;
  const [length, width, height] = loadSize;
  const xr = bx + r * c;
  const yr = by + r * s;
  const halfJib = 0.5 * crane.jib_length;
  const halfCj = 0.5 * crane.counter_jib_length;
  return [
    [bx, by, 0.5 * zj, halfMast, halfMast, 0.5 * zj, 0.0],
    [bx + halfJib * c, by + halfJib * s, zj + 0.5 * depth, halfJib, 0.5 * jibW, 0.5 * depth, phi],
    [
      bx - halfCj * c,
      by - halfCj * s,
      zj + 0.5 * (depth - drop),
      halfCj,
      0.5 * jibW,
      0.5 * (depth + drop),
      phi,
    ],
    [xr, yr, zj - 0.5 * trolleyH, 0.5 * g.trolley_length, 0.5 * jibW, 0.5 * trolleyH, phi],
    [
      xr,
      yr,
      0.5 * (ropeTop + ropeBottom),
      ropeHalf,
      ropeHalf,
      Math.max(0.5 * (ropeTop - ropeBottom), 1e-3),
      phi,
    ],
    [xr, yr, zHook + 0.5 * hookH, hookHalf, hookHalf, 0.5 * hookH, phi],
    [xr, yr, zHook - rigging - 0.5 * height, 0.5 * length, 0.5 * width, 0.5 * height, phi],
  ];
}

export function hookPoint(crane, q) {
  const [phi, r, h] = q;
  return [crane.base[0] + r * Math.cos(phi), crane.base[1] + r * Math.sin(phi), crane.jib_z - h];
}

export function wrapAngle(a) {
  const twoPi = 2 * Math.PI;
  return ((((a + Math.PI) % twoPi) + twoPi) % twoPi) - Math.PI;
}

// A plan track from the file (degrees) in SI, with the slew unwrapped for interpolation.
export function trackFromFile(entry) {
  const deg = Math.PI / 180;
  const slew = entry.q.slew_deg.map((v) => v * deg);
  for (let i = 1; i < slew.length; i++) {
    slew[i] = slew[i - 1] + wrapAngle(slew[i] - slew[i - 1]);
  }
  return {
    id: entry.id,
    module: entry.module,
    t: entry.t_s,
    slew,
    trolley: entry.q.trolley_m,
    hook: entry.q.hook_m,
    loaded: entry.loaded,
    events: entry.events,
    shielded: entry.shielded || null,
  };
}

// Index of the last time stamp at or before t (0 before the first).
export function stampAt(times, t) {
  let lo = 0;
  let hi = times.length - 1;
  if (t <= times[0]) return 0;
  if (t >= times[hi]) return hi;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (times[mid] <= t) lo = mid;
    else hi = mid;
  }
  return lo;
}

// q and loaded at time t: linear in between stamps, loaded as of the last stamp, still outside.
export function sampleTrack(track, t) {
  const i = stampAt(track.t, t);
  const j = Math.min(i + 1, track.t.length - 1);
  const span = track.t[j] - track.t[i];
  const f = span > 0 ? Math.min(Math.max((t - track.t[i]) / span, 0), 1) : 0;
  const lerp = (a) => a[i] + f * (a[j] - a[i]);
  return {
    q: [wrapAngle(lerp(track.slew)), lerp(track.trolley), lerp(track.hook)],
    loaded: track.loaded[i],
  };
}

// Whether the anti-collision shield changed the command of the step under way at time t (the plan
// flags the stamp that ends a step); false where no shield ran and outside the track.
export function shieldedAt(track, t) {
  if (!track.shielded || t < track.t[0]) return false;
  const i = stampAt(track.t, t);
  return i + 1 < track.t.length && track.shielded[i + 1];
}
