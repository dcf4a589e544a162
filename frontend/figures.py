"""Plotly figures of the dashboard and the reports (built here once, drawn by plotly.js).

Every axis carries its unit; gait-cycle figures run 0–100 % with the named normative reference band
(mean ± SD, grey) behind the trial's curves, as clinical gait reports draw them. Colours are the
Okabe–Ito palette, which stays readable with colour-vision deficiencies.
"""

from __future__ import annotations

import json
import textwrap
from dataclasses import dataclass, field

import plotly.graph_objects as go
import plotly.io as pio
from plotly.subplots import make_subplots

from frontend.data import PARAMETER_LABELS, QUANTITY_LABELS, Band

PALETTE = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442"]
REFERENCE_FILL = "rgba(110,110,110,0.22)"
FONT = dict(family="system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif", size=13, color="#1b1b1b")
# the baseline and the network keep their colours in every figure
CONTROLLER_COLOURS = {"position control": PALETTE[1], "ANN control": PALETTE[0]}
AXIS_NAMES = {"x": "anteroposterior x", "y": "mediolateral y", "z": "vertical z"}


@dataclass
class Figure:
    """One figure on a page: an id for the page's element, a title, the figure and a caption."""

    id: str
    title: str
    figure: go.Figure | None  # None: a heading and its caption only (e.g. a plane the file does not carry)
    caption: str = ""
    _json: str | None = field(default=None, repr=False, compare=False)

    def json(self) -> str:
        """The figure as compact JSON: floats to 5 significant digits (what a screen can show), no spaces."""
        if self._json is None:
            if self.figure is None:
                return ""
            doc = json.loads(pio.to_json(self.figure, validate=False, remove_uids=True))
            self._json = json.dumps(_compact(doc), separators=(",", ":"), ensure_ascii=False)
        return self._json

    def trace_names(self) -> list[str]:
        return [t.name for t in self.figure.data if t.name] if self.figure is not None else []


def _compact(v):
    if isinstance(v, float):
        return float(f"{v:.5g}") if v == v and v not in (float("inf"), float("-inf")) else None
    if isinstance(v, list):
        return [_compact(x) for x in v]
    if isinstance(v, dict):
        return {k: _compact(x) for k, x in v.items()}
    return v


@dataclass
class Curve:
    name: str
    band: Band
    color: str
    dash: str = "solid"
    show_sd: bool = True


def _rgba(hex_colour: str, alpha: float) -> str:
    h = hex_colour.lstrip("#")
    r, g, b = (int(h[i:i + 2], 16) for i in (0, 2, 4))
    return f"rgba({r},{g},{b},{alpha})"


# plotly_white's look in the few settings these figures use: the full template (every trace type's
# defaults, colour scales) is most of a figure's JSON and of the time plotly.js takes to draw it
_AXIS = dict(gridcolor="#EBF0F8", linecolor="#EBF0F8", zerolinecolor="#EBF0F8", zerolinewidth=2, ticks="",
             automargin=True, title=dict(standoff=15))
TEMPLATE = go.layout.Template(layout=dict(paper_bgcolor="white", plot_bgcolor="white", colorway=PALETTE,
                                          xaxis=_AXIS, yaxis=_AXIS, hoverlabel=dict(align="left"),
                                          annotationdefaults=dict(arrowcolor="#2a3f5f", arrowhead=0, arrowwidth=1),
                                          shapedefaults=dict(line=dict(color="#2a3f5f"))))


def _layout(fig: go.Figure, height: int = 380, legend_px: int = 58, **kw) -> go.Figure:
    margin = kw.pop("margin", dict(l=70, r=20, t=40, b=60))
    # the legend sits a fixed distance (legend_px) below the plot area, whatever the figure's height
    plot_h = max(120, height - margin.get("t", 40) - margin.get("b", 60))
    legend = kw.pop("legend", dict(orientation="h", yanchor="top", y=-min(0.6, legend_px / plot_h), x=0))
    layout = dict(template=TEMPLATE, font=FONT, height=height, margin=margin, legend=legend,
                  hovermode="x unified")
    layout.update(kw)
    fig.update_layout(**layout)
    return fig


def _none(v):
    return [None if x is None else x for x in v]


def _band_traces(band: Band, name: str, color_line: str, fill: str, group: str, show_legend: bool,
                 dash: str = "solid", show_sd: bool = True) -> list[go.Scatter]:
    x = band.percent
    out = []
    if show_sd:
        # mean ± SD as one closed outline (upper edge out, lower edge back), where both are known
        ok = [i for i, (m, s) in enumerate(zip(band.mean, band.sd)) if m is not None and s is not None]
        if ok:
            upper = [band.mean[i] + band.sd[i] for i in ok]
            lower = [band.mean[i] - band.sd[i] for i in reversed(ok)]
            out.append(go.Scatter(x=[x[i] for i in ok] + [x[i] for i in reversed(ok)], y=upper + lower, mode="lines",
                                  line=dict(width=0), fill="toself", fillcolor=fill, hoverinfo="skip",
                                  showlegend=False, legendgroup=group, name=f"{name} ± SD"))
    out.append(go.Scatter(x=x, y=_none(band.mean), mode="lines", name=name, legendgroup=group,
                          showlegend=show_legend, line=dict(color=color_line, width=2.4, dash=dash),
                          hovertemplate=f"{name}: %{{y:.2f}} {band.units}<extra></extra>"))
    return out


@dataclass
class Panel:
    title: str
    y_label: str
    curves: list[Curve]
    reference: Band | None = None
    note: str = ""  # written across a panel without curves ("not in this file")


@dataclass
class ToeOff:
    """A vertical line at the mean toe off of one side (% of its gait cycle)."""

    name: str
    percent: float
    color: str


def cycle_panels(fig_id: str, title: str, panels: list[Panel], cols: int = 1, caption: str = "",
                 height_per_row: int = 300, toe_off: list[ToeOff] | None = None) -> Figure:
    """Gait-cycle panels (0–100 %), each with the reference band behind its curves, and a dashed
    vertical line at each side's mean toe off on every panel that has curves."""
    rows = (len(panels) + cols - 1) // cols
    height = max(360, 80 + rows * height_per_row)
    plot_h = height - 40 - 100
    fig = make_subplots(rows=rows, cols=cols, subplot_titles=[p.title for p in panels], horizontal_spacing=0.1,
                        vertical_spacing=min(0.3, 105 / plot_h) if rows > 1 else 0.1)
    seen: set[str] = set()
    for i, p in enumerate(panels):
        r, c = i // cols + 1, i % cols + 1
        if p.reference is not None:
            name = f"reference: {p.reference.label}, mean ± SD" if p.reference.label else "reference, mean ± SD"
            for tr in _band_traces(p.reference, name, "rgba(90,90,90,0.9)", REFERENCE_FILL, "reference",
                                   name not in seen, dash="dot"):
                fig.add_trace(tr, row=r, col=c)
            seen.add(name)
        for cv in p.curves:
            for tr in _band_traces(cv.band, cv.name, cv.color, _rgba(cv.color, 0.16), cv.name, cv.name not in seen,
                                   dash=cv.dash, show_sd=cv.show_sd):
                fig.add_trace(tr, row=r, col=c)
            seen.add(cv.name)
        if p.curves:
            for to in toe_off or []:
                fig.add_vline(x=to.percent, line=dict(color=to.color, width=1.3, dash="dash"), row=r, col=c)
        elif p.note:
            axis = "" if i == 0 else str(i + 1)
            fig.add_annotation(text=p.note, xref=f"x{axis} domain", yref=f"y{axis} domain", x=0.5, y=0.5,
                               showarrow=False, font=dict(size=13, color="#4a4f57"))
        fig.update_xaxes(title_text="Gait cycle (%)", range=[0, 100], dtick=20, row=r, col=c,
                         title_standoff=4)
        fig.update_yaxes(title_text=p.y_label, row=r, col=c, showticklabels=bool(p.curves or p.reference))
    for to in toe_off or []:  # the lines in the legend: one line trace each, outside the plotted range
        fig.add_trace(go.Scatter(x=[None], y=[None], mode="lines", name=to.name, hoverinfo="skip",
                                 line=dict(color=to.color, width=1.3, dash="dash")), row=1, col=1)
    _layout(fig, height=height, margin=dict(l=70, r=20, t=40, b=100))
    return Figure(fig_id, title, fig, caption)


def y_label(quantity: str, units: str) -> str:
    return f"{QUANTITY_LABELS.get(quantity, quantity)} ({units})"


SI_CAPTION = {
    "capture": "SI = 2(X_R − X_L)/(X_R + X_L) × 100 %, X_L the left (for an amputee: the prosthetic) side, "
               "X_R the right side; 0 % is perfect symmetry, positive: the right side's value is larger. "
               "Error bars: SD over gait cycles.",
    "simulated": "SI = 2(X_R − X_L)/(X_R + X_L) × 100 %, X_L the prosthetic side of the simulated run, X_R the "
                 "able-bodied reference (the intact side of the capture the robot replayed); 0 % means the "
                 "prosthesis moves and loads like the healthy leg, positive: its value is smaller than the "
                 "reference's. Error bars: SD over gait cycles.",
}
SI_LIMITS = ((20, "±20 %: hip-angle limit"), (15, "±15 %: knee-angle limit"))


def _si_value_text(row: dict) -> str:
    """'prosthesis 35.0 °, reference 42.3 °' for a simulated run's SI entry (values in display units)."""
    if row.get("prosthetic_value") is None or row.get("reference_value") is None:
        return ""
    units = row.get("units", "")
    factor = 1.0
    if units in ("rad", "rad/s"):
        import math

        factor, units = 180.0 / math.pi, "°" if units == "rad" else "°/s"
    return (f"<br>prosthesis {row['prosthetic_value'] * factor:.2f} {units}, "
            f"reference {row['reference_value'] * factor:.2f} {units}")


def si_figure(fig_id: str, title: str, groups: list[tuple[str, list[dict]]], caption: str = "",
              y_range: tuple[float, float] | None = None, kind: str = "capture") -> Figure:
    """Symmetry index per parameter (Fig. 10): one bar group per trial or prosthesis, ± SD, the value
    written on each bar, and the suitability limits as dashed lines labelled in the right margin."""
    fig = go.Figure()
    order = list(PARAMETER_LABELS)
    params = sorted({r["parameter"] for _, rows in groups for r in rows},
                    key=lambda p: order.index(p) if p in order else 99)
    labels = [PARAMETER_LABELS.get(p, p) for p in params]
    for i, (name, rows) in enumerate(groups):
        by = {r["parameter"]: r for r in rows}
        ys = [by.get(p, {}).get("si_percent_mean") for p in params]
        fig.add_trace(go.Bar(
            x=labels, y=ys, name=name, marker_color=PALETTE[i % len(PALETTE)],
            text=["" if v is None else f"{v:.1f}" for v in ys], textposition="inside", insidetextanchor="start",
            textfont=dict(size=11, color="#fff"), constraintext="none",
            customdata=[_si_value_text(by.get(p, {})) for p in params],
            error_y=dict(type="data", array=[by.get(p, {}).get("si_percent_sd") or 0 for p in params], visible=True,
                         thickness=1.2, width=4, color="#333"),
            hovertemplate=f"{name}<br>%{{x}}: SI %{{y:.1f}} % %{{customdata}}<extra></extra>"))
    for y, text in SI_LIMITS:
        for sign in (1, -1):
            fig.add_hline(y=sign * y, line=dict(color="#8a8a8a", width=1, dash="dash" if y == 20 else "dot"))
        fig.add_annotation(xref="paper", x=1.0, xanchor="left", yref="y", y=y, yanchor="bottom" if y == 20 else "top",
                           text=text,
                           showarrow=False, font=dict(size=11, color="#4a4f57"), xshift=6)
    fig.update_yaxes(title_text="Symmetry index SI (%)", zeroline=True, zerolinecolor="#333", zerolinewidth=1.5)
    if y_range is not None:
        fig.update_yaxes(range=list(y_range))
    fig.update_xaxes(title_text="Parameter (per gait cycle: range of angles and velocities, peak of moments and GRF)",
                     tickangle=0, tickvals=labels, ticktext=["<br>".join(textwrap.wrap(x, 14)) for x in labels])
    _layout(fig, height=460, barmode="group", hovermode="closest", bargap=0.25, legend_px=92,
            margin=dict(l=70, r=175, t=30, b=120))
    return Figure(fig_id, title, fig, caption or SI_CAPTION.get(kind, SI_CAPTION["capture"]))


def si_range(groups: list[tuple[str, list[dict]]]) -> tuple[float, float]:
    """A y range that holds every bar with its SD and the ±20 % limits (to share between figures)."""
    lo, hi = -25.0, 25.0
    for _name, rows in groups:
        for r in rows:
            m, sd = r.get("si_percent_mean"), r.get("si_percent_sd") or 0.0
            if m is None:
                continue
            lo, hi = min(lo, m - sd), max(hi, m + sd)
    pad = 0.12 * (hi - lo)
    return lo - pad, hi + pad


def tracking_time_figure(fig_id: str, title: str, series: list[tuple[str, dict]], which: str = "position",
                         caption: str = "") -> Figure:
    """Pelvic tracking error (reference − tracked) per axis over time (Figs. 6–7)."""
    key, unit = ("position_mm", "mm") if which == "position" else ("velocity_mm_s", "mm/s")
    fig = make_subplots(rows=3, cols=1, shared_xaxes=True, vertical_spacing=0.06,
                        subplot_titles=[f"{AXIS_NAMES[a]}" for a in "xyz"])
    for i, (name, s) in enumerate(series):
        colour = CONTROLLER_COLOURS.get(name, PALETTE[i % len(PALETTE)])
        for r, a in enumerate("xyz", start=1):
            fig.add_trace(go.Scatter(x=s["time_s"], y=s[key][a], mode="lines", name=name, legendgroup=name,
                                     showlegend=r == 1, line=dict(color=colour, width=1.4),
                                     hovertemplate=f"{name}: %{{y:.2f}} {unit}<extra></extra>"), row=r, col=1)
            fig.update_yaxes(title_text=f"error ({unit})", row=r, col=1)
    fig.update_xaxes(title_text="Time (s)", row=3, col=1)
    _layout(fig, height=620)
    return Figure(fig_id, title, fig, caption)


def _categories(rows: list[dict]) -> list:
    """Bar positions: grouped by speed then prosthesis (a two-level axis) when the rows say so."""
    if rows and all("speed_mps" in r and "prosthesis" in r for r in rows):
        return [[f"{r['speed_mps']:g} m/s" for r in rows], [r["prosthesis"] for r in rows]]
    return [r["group"] for r in rows]


def rmse_figure(fig_id: str, title: str, rows: list[dict], which: str = "position", caption: str = "") -> Figure:
    """RMSE per axis for each run and controller. ``rows``: {speed_mps, prosthesis (or group), controller,
    x, y, z} (m or m/s); the bars are grouped by speed, then prosthesis."""
    unit = "mm" if which == "position" else "mm/s"
    fig = make_subplots(rows=1, cols=3, subplot_titles=[AXIS_NAMES[a] for a in "xyz"], horizontal_spacing=0.06)
    controllers = []
    for r in rows:
        if r["controller"] not in controllers:
            controllers.append(r["controller"])
    controllers.sort(key=lambda c: list(CONTROLLER_COLOURS).index(c) if c in CONTROLLER_COLOURS else 9)
    for i, c in enumerate(controllers):
        sel = [r for r in rows if r["controller"] == c]
        for k, a in enumerate("xyz", start=1):
            fig.add_trace(go.Bar(x=_categories(sel), y=[r[a] * 1000.0 for r in sel], name=c, legendgroup=c,
                                 showlegend=k == 1, marker_color=CONTROLLER_COLOURS.get(c, PALETTE[i % len(PALETTE)]),
                                 hovertemplate=f"{c}<br>%{{x}}: %{{y:.2f}} {unit}<extra></extra>"), row=1, col=k)
        fig.update_yaxes(title_text=f"RMSE ({unit})", row=1, col=1)
    fig.update_xaxes(tickfont=dict(size=10))
    _layout(fig, height=470, barmode="group", hovermode="closest", legend_px=70, margin=dict(l=70, r=20, t=40, b=110))
    return Figure(fig_id, title, fig, caption)


WRENCH_AXES = (("fx_n", "force fx", "N"), ("fy_n", "force fy", "N"), ("fz_n", "force fz", "N"),
               ("tx_nm", "torque τx", "N·m"), ("ty_nm", "torque τy", "N·m"), ("tz_nm", "torque τz", "N·m"))


def interface_figure(fig_id: str, title: str, rows: list[dict], caption: str = "") -> Figure:
    """Table IV drawn: mean (± SD over strides) interface force and torque per speed, one bar per
    prosthesis. ``rows``: {prosthesis, speed_mps, mean: {fx_n…}, sd: {fx_n…}}."""
    fig = make_subplots(rows=2, cols=3, subplot_titles=[f"{label} ({unit})" for _k, label, unit in WRENCH_AXES],
                        horizontal_spacing=0.07, vertical_spacing=0.2)
    names = []
    for r in rows:
        if r["prosthesis"] not in names:
            names.append(r["prosthesis"])
    for i, name in enumerate(names):
        sel = [r for r in rows if r["prosthesis"] == name]
        for j, (key, label, unit) in enumerate(WRENCH_AXES):
            fig.add_trace(go.Bar(
                x=[f"{r['speed_mps']:g} m/s" for r in sel], y=[(r["mean"] or {}).get(key) for r in sel], name=name,
                legendgroup=name, showlegend=j == 0, marker_color=PALETTE[i % len(PALETTE)],
                error_y=dict(type="data", array=[(r["sd"] or {}).get(key) or 0 for r in sel], visible=True,
                             thickness=1.1, width=3, color="#333"),
                hovertemplate=f"{name}<br>%{{x}}: {label} %{{y:.2f}} {unit}<extra></extra>"),
                row=j // 3 + 1, col=j % 3 + 1)
        fig.update_yaxes(title_text="N", row=1, col=1)
        fig.update_yaxes(title_text="N·m", row=2, col=1)
    fig.update_yaxes(zeroline=True, zerolinecolor="#444")
    _layout(fig, height=620, barmode="group", hovermode="closest", margin=dict(l=70, r=20, t=40, b=70))
    return Figure(fig_id, title, fig, caption or "Mean (error bars: SD) over strides of the wrench the leg exerts "
                  "on the robot, in the six-axis sensor's frame (x forward, y left, z up at the home pose).")


def series_figure(fig_id: str, title: str, panels: list[tuple[str, str, dict]], caption: str = "") -> Figure:
    """Time series panels: (panel title, y label with unit, {"time_s", "channels"})."""
    fig = make_subplots(rows=len(panels), cols=1, shared_xaxes=True, vertical_spacing=0.08,
                        subplot_titles=[p[0] for p in panels])
    for r, (_t, ylab, s) in enumerate(panels, start=1):
        for i, (name, values) in enumerate(s["channels"].items()):
            fig.add_trace(go.Scatter(x=s["time_s"], y=values, mode="lines", name=name,
                                     line=dict(color=PALETTE[i % len(PALETTE)], width=1.3)), row=r, col=1)
        fig.update_yaxes(title_text=ylab, row=r, col=1)
    fig.update_xaxes(title_text="Time (s)", row=len(panels), col=1)
    _layout(fig, height=260 * len(panels) + 100)
    return Figure(fig_id, title, fig, caption)


def loss_figure(fig_id: str, loss: dict, caption: str = "") -> Figure:
    fig = go.Figure()
    for i, (name, label) in enumerate((("train", "training"), ("val", "validation"))):
        values = loss.get(name) or []
        if values:
            fig.add_trace(go.Scatter(x=list(range(1, len(values) + 1)), y=values, mode="lines+markers", name=label,
                                     line=dict(color=PALETTE[i], width=2)))
    fig.update_xaxes(title_text="Epoch", dtick=max(1, len(loss.get("train") or []) // 10))
    fig.update_yaxes(title_text="MSE (outputs scaled to 0–1)", type="log")
    _layout(fig, height=360)
    return Figure(fig_id, "Loss curves", fig, caption)


def model_cycles_figure(fig_id: str, group: str, cycles: dict, caption: str = "") -> Figure:
    """Benchmark (synthetic) against fitted parameters over the gait cycle: median with 25–75 % bands."""
    names = list(cycles)
    cols = 2 if len(names) > 1 else 1
    rows = (len(names) + cols - 1) // cols
    fig = make_subplots(rows=rows, cols=cols, subplot_titles=[n.replace("_", " ") for n in names],
                        horizontal_spacing=0.1, vertical_spacing=0.16)
    for i, n in enumerate(names):
        d = cycles[n]
        r, c = i // cols + 1, i % cols + 1
        for j, (key, label) in enumerate((("synthetic", "benchmark (synthetic)"), ("fitted", "network"))):
            b = d.get(key) or {}
            band = Band(d["percent"], b.get("median", []), [None] * len(d["percent"]), d.get("n_cycles", 0),
                        d.get("units", ""))
            col = PALETTE[j]
            fig.add_trace(go.Scatter(x=d["percent"], y=b.get("p75"), mode="lines", line=dict(width=0),
                                     showlegend=False, hoverinfo="skip", legendgroup=label), row=r, col=c)
            fig.add_trace(go.Scatter(x=d["percent"], y=b.get("p25"), mode="lines", line=dict(width=0),
                                     fill="tonexty", fillcolor=_rgba(col, 0.18), showlegend=False, hoverinfo="skip",
                                     legendgroup=label), row=r, col=c)
            fig.add_trace(go.Scatter(x=d["percent"], y=band.mean, mode="lines", name=f"{label}, median (25–75 %)",
                                     legendgroup=label, showlegend=i == 0, line=dict(color=col, width=2.2,
                                                                                     dash="solid" if j else "dot")),
                          row=r, col=c)
        fig.update_xaxes(title_text="Gait cycle (%)", range=[0, 100], dtick=20, row=r, col=c)
        fig.update_yaxes(title_text=f"{n.replace('_', ' ')} ({d.get('units', '')})", row=r, col=c)
    title = f"Gait-cycle bands, {group} subjects"
    _layout(fig, height=120 + rows * 300)
    return Figure(fig_id, title, fig, caption)


def bypass_figure(fig_id: str, median_cycles: dict, caption: str = "") -> Figure:
    """Bypass test: the simulated leg's joint angles against the benchmark's, median over cycles."""
    joints = [j for j in ("thigh", "knee", "ankle") if j in median_cycles]
    fig = make_subplots(rows=1, cols=len(joints), subplot_titles=[f"{j} angle" for j in joints], horizontal_spacing=0.08)
    for c, j in enumerate(joints, start=1):
        d = median_cycles[j]
        for k, (key, label, dash) in enumerate((("benchmark", "benchmark (recorded)", "dot"),
                                                ("simulated", "simulated OSL leg", "solid"))):
            y = d.get(key) or []
            x = list(range(len(y))) if len(y) != 101 else list(range(101))
            fig.add_trace(go.Scatter(x=x, y=y, mode="lines", name=label, legendgroup=label, showlegend=c == 1,
                                     line=dict(color=PALETTE[k], width=2.2, dash=dash)), row=1, col=c)
        fig.update_xaxes(title_text="Gait cycle (%)", range=[0, 100], dtick=20, row=1, col=c)
        fig.update_yaxes(title_text=f"{j} angle (deg)", row=1, col=c)
    _layout(fig, height=400)
    return Figure(fig_id, "Bypass test: joint angles over the gait cycle", fig, caption or
                  "Median over gait cycles of the benchmark trial and of the simulated leg under impedance control.")
