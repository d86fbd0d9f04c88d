// Plain SVG charts (no library): a few series of (x, y) points against
// linear axes with round ticks, as lines, dots or both, plus a colour scale
// for the heat map. Colours come from CSS classes (series-0, series-1, …)
// so the charts follow the light and dark themes.

import { h } from "./ui.js";

/** About `count` round tick values covering [lo, hi]. */
export function ticks(lo, hi, count = 5) {
  if (!(hi > lo)) return [lo];
  const step0 = (hi - lo) / count;
  const mag = 10 ** Math.floor(Math.log10(step0));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((s) => s >= step0) || step0;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(+v.toPrecision(12));
  return out;
}

function format(v) {
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a >= 1000 || a < 0.01) return v.toExponential(1).replace("e+", "e");
  return String(+v.toPrecision(3));
}

/**
 * An SVG chart. `series`: [{name, points: [[x, y], …], dots?, line?}];
 * `label`: what the chart shows (its accessible name); `xLabel`, `yLabel`.
 * Points with a null y are left out. Returns an <svg> (or a note when
 * there is nothing to draw).
 */
export function chart({ series, label, xLabel, yLabel, width = 560, height = 220, xFormat = format, yFormat = format, yZero = true, xInteger = false }) {
  const all = series.flatMap((s) => s.points.filter((p) => p[1] !== null && Number.isFinite(p[1])));
  if (all.length === 0) return h("p", { class: "message note" }, `${label}: nothing to plot yet.`);
  const pad = { left: 56, right: 12, top: series.length > 1 ? 22 : 12, bottom: 38 };
  let [x0, x1] = extent(all.map((p) => p[0]));
  let [y0, y1] = extent(all.map((p) => p[1]));
  if (yZero) y0 = Math.min(0, y0);
  if (x0 === x1) [x0, x1] = [x0 - 1, x1 + 1];
  if (y0 === y1) [y0, y1] = y1 === 0 ? [0, 1] : [Math.min(0, y0), y1 * 1.1];
  y1 += (y1 - y0) * 0.05;
  const X = (x) => pad.left + ((x - x0) / (x1 - x0)) * (width - pad.left - pad.right);
  const Y = (y) => height - pad.bottom - ((y - y0) / (y1 - y0)) * (height - pad.top - pad.bottom);
  const svg = h("svg", {
    viewBox: `0 0 ${width} ${height}`,
    class: "chart",
    role: "img",
    "aria-label": `${label}: ${yLabel} against ${xLabel}`,
    preserveAspectRatio: "xMidYMid meet",
  });
  svg.append(h("title", {}, label));
  const grid = h("g", { class: "grid" });
  for (const t of ticks(y0, y1)) {
    grid.append(h("line", { x1: pad.left, x2: width - pad.right, y1: Y(t), y2: Y(t) }));
    grid.append(h("text", { x: pad.left - 6, y: Y(t) + 4, "text-anchor": "end" }, yFormat(t)));
  }
  let xt = ticks(x0, x1, 8);
  if (xInteger) xt = xt.filter((t) => Number.isInteger(t));
  for (const t of xt) {
    grid.append(h("line", { class: "tick", x1: X(t), x2: X(t), y1: height - pad.bottom, y2: height - pad.bottom + 4 }));
    grid.append(h("text", { x: X(t), y: height - pad.bottom + 16, "text-anchor": "middle" }, xFormat(t)));
  }
  grid.append(h("line", { class: "axis", x1: pad.left, x2: width - pad.right, y1: height - pad.bottom, y2: height - pad.bottom }));
  grid.append(h("line", { class: "axis", x1: pad.left, x2: pad.left, y1: pad.top, y2: height - pad.bottom }));
  grid.append(h("text", { class: "axis-label", x: (pad.left + width - pad.right) / 2, y: height - 4, "text-anchor": "middle" }, xLabel));
  grid.append(
    h("text", { class: "axis-label", x: 12, y: (pad.top + height - pad.bottom) / 2, "text-anchor": "middle", transform: `rotate(-90 12 ${(pad.top + height - pad.bottom) / 2})` }, yLabel),
  );
  svg.append(grid);
  series.forEach((s, i) => {
    const pts = s.points.filter((p) => p[1] !== null && Number.isFinite(p[1]));
    const g = h("g", { class: `series series-${s.index ?? i}` });
    if (s.line !== false && pts.length > 1) {
      g.append(h("polyline", { points: pts.map((p) => `${X(p[0]).toFixed(1)},${Y(p[1]).toFixed(1)}`).join(" ") }));
    }
    if (s.dots !== false) {
      for (const p of pts) {
        const dot = h("circle", { cx: X(p[0]).toFixed(1), cy: Y(p[1]).toFixed(1), r: pts.length > 200 ? 1.5 : 3 });
        dot.append(h("title", {}, `${s.name}: ${xLabel} ${xFormat(p[0])}, ${yFormat(p[1])}`));
        g.append(dot);
      }
    }
    svg.append(g);
  });
  if (series.length > 1) {
    const legend = h("g", { class: "legend" });
    const widthOf = (s) => 24 + s.name.length * 7;
    let x = width - pad.right - series.reduce((n, s) => n + widthOf(s), 0);
    series.forEach((s, i) => {
      legend.append(h("rect", { class: `swatch series-${s.index ?? i}`, x, y: 0, width: 10, height: 10 }));
      legend.append(h("text", { x: x + 14, y: 9 }, s.name));
      x += widthOf(s);
    });
    svg.append(legend);
  }
  return svg;
}

function extent(values) {
  let lo = Infinity;
  let hi = -Infinity;
  for (const v of values) {
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  return [lo, hi];
}

/**
 * A perceptual colour for t in [0, 1]: a short viridis-like ramp (dark
 * blue → teal → yellow), readable on light and dark backgrounds.
 */
export function ramp(t) {
  const stops = [
    [68, 1, 84],
    [59, 82, 139],
    [33, 145, 140],
    [94, 201, 98],
    [253, 231, 37],
  ];
  const x = Math.min(1, Math.max(0, Number.isFinite(t) ? t : 0)) * (stops.length - 1);
  const i = Math.min(stops.length - 2, Math.floor(x));
  const f = x - i;
  const c = stops[i].map((a, k) => Math.round(a + (stops[i + 1][k] - a) * f));
  return `rgb(${c[0]}, ${c[1]}, ${c[2]})`;
}
