"""The whole identification: logs -> chunks -> equation error -> output error -> uncertainty ->
validation, plus the report's tables and text (pure; logs.py writes them)."""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from frankctl.params import RobotParams
from frankctl.sysid import paramspace as ps
from frankctl.sysid.equation_error import EEResult, equation_error
from frankctl.sysid.errors import DataError
from frankctl.sysid.model import CHANNELS, KIND_NAMES, simulate_chunks
from frankctl.sysid.output_error import COMPARED, OEOptions, OEResult, output_error
from frankctl.sysid.segments import Chunking, Dataset, LogArrays, build_dataset, derivatives, make_chunks
from frankctl.sysid.uncertainty import Uncertainty
from frankctl.sysid.validate import Validation, validate


@dataclass
class FitOptions:
    """How the logs are cut and fitted; the defaults are the ones docs/sysid.md measures."""

    max_chunk_s: float = 0.5        # longest chunk simulated from one initial state [s]
    min_chunk_rows: int = 30        # shorter single-phase segments are left out
    holdout_every: int = 5          # every 5th chunk of each kind is held out (0: none)
    sg_window_s: float = 0.031      # Savitzky–Golay window for the EE derivatives [s]
    sg_polyorder: int = 4
    output_error: bool = True       # False: stop at the equation-error estimate
    substeps: int = 1
    max_nfev: int = 100
    min_rows_per_param: int = 200   # samples a parameter must act on to be fitted at all
    autocorrelation: bool = True    # inflate errors for autocorrelated residuals
    # (stage, evaluations, cost) after each residual evaluation of the output-error fit, and once
    # at the start of each other stage with evaluations 0; the fit itself prints nothing.
    progress: Callable[[str, int, float], None] | None = None


@dataclass
class ParamRow:
    """One fitted parameter: prior, equation-error and final estimate, standard error, interval."""

    name: str
    prior: float
    ee: float                # equation-error estimate (NaN if that step left it at the prior)
    estimate: float
    se: float
    ci_low: float
    ci_high: float
    method: str              # "output error" | "equation error"
    warnings: list[str] = field(default_factory=list)

    @property
    def rel_se(self) -> float:
        return self.se / abs(self.estimate) if self.estimate else math.inf


@dataclass
class FitResult:
    """A finished fit: the fitted RobotParams and everything the report shows about them."""

    params: RobotParams
    prior: RobotParams
    names: list[str]
    table: list[ParamRow]
    unc: Uncertainty
    ee: EEResult
    oe: OEResult | None
    validation: Validation
    dataset: Dataset
    chunking: Chunking
    data: dict
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def value(self, name: str) -> float:
        return ps.value_of(self.params, name)


def parse_fit_names(text: str | list[str]) -> list[str]:
    """The parameters to fit, from "k,b1" or a list, repeats dropped; DataError for none or an unknown name."""
    items = text.split(",") if isinstance(text, str) else list(text)
    names: list[str] = []
    for raw in items:
        n = raw.strip()
        if n and n not in names:
            names.append(n)
    if not names:
        raise DataError("--fit: no parameter names given (e.g. --fit k,gamma,b1,f1)")
    known = ps.numeric_fields()
    bad = [n for n in names if n not in known]
    if bad:
        raise DataError(f"--fit: unknown parameter(s) {', '.join(bad)}; numeric robot parameters are "
                        f"{', '.join(known)}")
    return names


def influences(prior: RobotParams, names: list[str]) -> dict[str, set]:
    """Where each parameter acts; a DataError for one that acts nowhere a log can see."""
    where = {}
    for n in names:
        where[n] = ps.influence(prior, n)
        if not where[n]:
            raise DataError(f"--fit {n}: {n} does not enter the equations of motion within a phase "
                            "(it acts only through limits, impacts or the boom geometry), so logs cannot identify it")
    return where


def _check_data(ds: Dataset, chunking: Chunking, prior: RobotParams, names: list[str],
                opt: FitOptions) -> dict[str, set]:
    fit_chunks = [c for c in chunking.chunks if not c.holdout]
    files = ", ".join(ds.names)
    if not fit_chunks:
        raise DataError(f"{files}: no usable data: every single-phase segment is shorter than "
                        f"{opt.min_chunk_rows} samples ({len(ds.t)} samples in all)")
    rows_by_kind = {k: sum(c.n for c in fit_chunks if c.kind == k) for k in KIND_NAMES}
    where = influences(prior, names)
    for n in names:
        inf = where[n]
        kinds = {k for k, _ in inf}
        have = sum(rows_by_kind[k] for k in kinds)
        if have < opt.min_rows_per_param:
            need = " or ".join(sorted({KIND_NAMES[k] for k in kinds}))
            got = ", ".join(f"{rows_by_kind[k]} {KIND_NAMES[k]}" for k in sorted(kinds))
            hint = {"stance": "drops onto the leg", "flight": "flight with the hip or SEA moving",
                    "held": "SEA chirps on the bench"}
            raise DataError(
                f"too little data for {n}: it acts in {ps.describe(inf)}, and {files} give(s) {got} sample(s) "
                f"usable for fitting (at least {opt.min_rows_per_param} {need} samples needed). Record "
                f"{' or '.join(hint[KIND_NAMES[k]] for k in sorted(kinds))}, e.g. "
                "`frankctl sysid excite configs/sysid_excite.yaml`")
    n_res = sum(c.n * len(COMPARED[c.kind]) for c in fit_chunks)
    n_free = len(names) + sum({0: 4, 1: 6, 2: 2}[c.kind] for c in fit_chunks)
    if n_res < 2 * n_free:
        raise DataError(f"{files}: too little data: {n_res} measurements for {n_free} unknowns "
                        f"({len(names)} parameters and the chunks' initial states)")
    return where


def fit(logs: list[LogArrays], prior: RobotParams, names: list[str], options: FitOptions | None = None) -> FitResult:
    """Fit ``names`` of ``prior`` to the logs: single-phase chunks, an equation-error estimate,
    then (``options.output_error``) output error on the simulated chunks, the uncertainty of
    the estimate and a validation on the held-out chunks (docs/sysid.md). DataError when the
    logs cannot identify what is asked."""
    opt = options or FitOptions()
    names = parse_fit_names(names)
    ds = build_dataset(logs)
    if not math.isfinite(ds.dt) or ds.dt <= 0:
        raise DataError(f"{', '.join(ds.names)}: too little data: need at least two samples")
    derivatives(ds, opt.sg_window_s, opt.sg_polyorder)
    chunking = make_chunks(ds, opt.max_chunk_s, opt.min_chunk_rows, opt.holdout_every)
    _check_data(ds, chunking, prior, names, opt)
    fit_chunks = [c for c in chunking.chunks if not c.holdout]
    use = np.zeros(len(ds.t), dtype=bool)
    for c in fit_chunks:
        use[c.start:c.stop] = True
    warnings: list[str] = []
    notes: list[str] = list(chunking.notes)
    say = opt.progress or (lambda stage, n, cost: None)
    say("equation error", 0, math.nan)
    ee = equation_error(ds, use, prior, names)
    if ee.skipped:
        notes.append(f"equation error left {', '.join(ee.skipped)} at the prior (not linear in the "
                     "equations); output error fits them")
    start = {n: ee.values.get(n, ps.value_of(prior, n)) for n in names}
    # An equation-error value outside the schema's bounds (friction < 0 from a biased first
    # estimate) is no starting point.
    for n in names:
        lo = ps.lower_bound(n)
        if start[n] <= lo:
            start[n] = ps.value_of(prior, n)
    oe = None
    if opt.output_error:
        oe = output_error(ds, fit_chunks, prior, names, start,
                          OEOptions(substeps=opt.substeps, max_nfev=opt.max_nfev, autocorrelation=opt.autocorrelation,
                                    progress=opt.progress))
        unc, values, method = oe.unc, oe.values, "output error"
        notes += oe.notes
        warnings += [n for n in oe.notes if "Gauss-Newton" in n]
        if not oe.success:
            warnings.append(f"output error did not converge ({oe.message}); the estimates may be off")
    else:
        if ee.unc is None or ee.skipped:
            raise DataError(f"--no-output-error: equation error cannot estimate {', '.join(ee.skipped) or names}")
        unc, values, method = ee.unc, dict(ee.values), "equation error"
    for n in names:
        lo = ps.lower_bound(n)
        if values[n] < lo or (values[n] == lo and lo > 0):
            warnings.append(f"{n}: estimate {values[n]:.4g} at/below its physical bound {lo}; clipped")
            values[n] = max(values[n], lo + 1e-12)
    fitted = ps.with_values(prior, values)
    rows = []
    for i, n in enumerate(names):
        w = [m for m in unc.warnings if m.startswith(n + ":") or m.startswith(n + " and ") or f" and {n} " in m]
        rows.append(ParamRow(n, ps.value_of(prior, n), ee.values.get(n, math.nan), values[n], float(unc.se[i]),
                             float(unc.ci_low[i]), float(unc.ci_high[i]), method, w))
    warnings += unc.warnings
    say("held-out validation", 0, math.nan)
    val = validate(ds, chunking.chunks, fitted, prior, substeps=opt.substeps)
    notes += val.notes
    data = {
        "files": ds.names,
        "samples": int(len(ds.t)),
        "sample_period_s": ds.dt,
        "segments": len(ds.seg_bounds),
        "chunks_fit": len(fit_chunks),
        "chunks_holdout": sum(c.holdout for c in chunking.chunks),
        "samples_fit_by_kind": {KIND_NAMES[k]: int(sum(c.n for c in fit_chunks if c.kind == k)) for k in KIND_NAMES},
        "encoder_noise": {f"{KIND_NAMES[k]} {CHANNELS[c]}": float(ds.noise[k, c])
                          for k in KIND_NAMES for c in range(3) if ds.noise is not None and np.isfinite(ds.noise[k, c])},
    }
    return FitResult(fitted, prior, names, rows, unc, ee, oe, val, ds, chunking, data, warnings, notes)


def fitted_traces(res: FitResult) -> np.ndarray:
    """Simulated channels on the fit chunks at the solution (for residual plots)."""
    out = np.full((len(res.dataset.t), 3), np.nan)
    if res.oe is None:
        return out
    ch = res.oe.chunks
    simulate_chunks(np.array([c.kind for c in ch], dtype=np.int64), np.array([c.start for c in ch], dtype=np.int64),
                    np.array([c.n for c in ch], dtype=np.int64), res.oe.X0, res.dataset.t, res.dataset.u_leg,
                    res.dataset.u_hip, ps.vector(res.params, {}), 1, out)
    return out


# --------------------------------------------------------------------------- report content

def _g(v: float, digits: int = 5) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{v:.{digits}g}"


def tables(res: FitResult, truth: RobotParams | None = None) -> dict[str, tuple[list[str], list[dict]]]:
    """The report's CSV tables (estimates, correlation, validation): name -> (columns, rows)."""
    est_cols = ["name", "prior", "ee_estimate", "estimate", "se", "rel_se", "ci95_low", "ci95_high", "method", "warnings"]
    est = [{"name": r.name, "prior": r.prior, "ee_estimate": r.ee, "estimate": r.estimate, "se": r.se,
            "rel_se": r.rel_se, "ci95_low": r.ci_low, "ci95_high": r.ci_high, "method": r.method,
            "warnings": " | ".join(r.warnings)} for r in res.table]
    if truth is not None:
        est_cols.insert(1, "truth")
        for row in est:
            row["truth"] = ps.value_of(truth, row["name"])
    corr = [{"name": n, **{m: float(res.unc.corr[i, j]) for j, m in enumerate(res.names)}}
            for i, n in enumerate(res.names)]
    val = [{"channel": s.label, "samples": s.n, "nrmse_fitted": s.nrmse, "nrmse_prior": s.nrmse_prior,
            "rmse_fitted": s.rmse, "rmse_prior": s.rmse_prior} for s in res.validation.scores]
    return {
        "estimates": (est_cols, est),
        "correlation": (["name", *res.names], corr),
        "validation": (["channel", "samples", "nrmse_fitted", "nrmse_prior", "rmse_fitted", "rmse_prior"], val),
    }


def summary(res: FitResult) -> dict:
    """fit.json's content: estimates, correlation, conditioning, residuals, validation, hashes."""
    u = res.unc
    return {
        "fitted": {r.name: r.estimate for r in res.table},
        "estimates": [r.__dict__ | {"rel_se": r.rel_se} for r in res.table],
        "correlation": {"names": res.names, "matrix": u.corr},
        "condition_number": {"equation_error_regressor": res.ee.cond, "output_error_jacobian": u.cond},
        "residuals": {"reduced_chi2": u.s2, "lag1_autocorrelation": u.rho1, "variance_inflation": u.inflation,
                      "n": u.n, "dof": u.dof,
                      "sigma": res.oe.sigma if res.oe else res.ee.sigma},
        "equation_error": {"estimated": res.ee.names, "left_at_prior": res.ee.skipped, "rows": res.ee.rows,
                           "sigma": res.ee.sigma, "values": res.ee.values},
        "output_error": None if res.oe is None else {"success": res.oe.success, "message": res.oe.message,
                                                      "nfev": res.oe.nfev, "residuals": res.oe.n_residuals,
                                                      "gauss_newton_step_se": res.oe.gn_step_se},
        "validation": [s.__dict__ for s in res.validation.scores],
        "data": res.data,
        "warnings": res.warnings,
        "notes": res.notes,
        "prior_params_hash": res.prior.params_hash(),
        "fitted_params_hash": res.params.params_hash(),
    }


def markdown(res: FitResult, header: list[str], truth: RobotParams | None = None) -> str:
    """report.md: ``header`` lines, then the estimates, correlations and validation as Markdown."""
    u = res.unc
    L: list[str] = ["# frankctl sysid fit", ""]
    L += [f"- {h}" for h in header]
    d = res.data
    L += [f"- data: {d['samples']} samples at {1 / d['sample_period_s']:.0f} Hz, {d['segments']} single-phase "
          f"segments, {d['chunks_fit']} chunks fitted / {d['chunks_holdout']} held out; fitted samples by kind: "
          + ", ".join(f"{k} {v}" for k, v in d["samples_fit_by_kind"].items()), ""]
    L += ["## Estimates", "",
          f"{res.table[0].method if res.table else ''}; standard errors from the Jacobian of the "
          f"noise-weighted residuals (reduced chi-square {u.s2:.3f}, lag-1 autocorrelation {u.rho1:+.3f}, "
          f"variance inflation {u.inflation:.3f}); {100 * u.level:.0f} % intervals.", ""]
    cols = ["parameter"] + (["truth"] if truth is not None else []) + ["prior", "equation error", "estimate", "std. error",
                                                          "rel. SE", "95 % interval"] + (
        ["error", "truth inside"] if truth is not None else [])
    L += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in res.table:
        cells = [r.name] + ([_g(ps.value_of(truth, r.name))] if truth is not None else []) + [
            _g(r.prior), _g(r.ee), _g(r.estimate, 6), _g(r.se, 3), f"{100 * r.rel_se:.2f} %",
            f"[{_g(r.ci_low, 6)}, {_g(r.ci_high, 6)}]"]
        if truth is not None:
            t = ps.value_of(truth, r.name)
            cells += [f"{100 * (r.estimate / t - 1):+.3f} %", "yes" if r.ci_low <= t <= r.ci_high else "no"]
        L.append("| " + " | ".join(cells) + " |")
    L += ["", "## Correlation of the estimates", "", "| | " + " | ".join(res.names) + " |",
          "|---|" + "---|" * len(res.names)]
    for i, n in enumerate(res.names):
        L.append(f"| {n} | " + " | ".join(f"{u.corr[i, j]:+.2f}" for j in range(len(res.names))) + " |")
    L += ["", "## Conditioning", "",
          f"- equation-error regressor (column-normalised, noise-weighted): {_g(res.ee.cond, 4)}",
          f"- output-error Jacobian (column-normalised, initial states projected out): {_g(u.cond, 4)}", ""]
    L += ["## Validation on held-out chunks", "",
          "Initial state estimated on each chunk's first 20 % with the parameters fixed, then simulated "
          "to its end; NRMSE = ||sim − meas|| / ||meas − chunk mean|| on the rest.", "",
          "| channel | samples | NRMSE fitted | NRMSE prior | RMSE fitted | RMSE prior |",
          "|---|---|---|---|---|---|"]
    for s in res.validation.scores:
        L.append(f"| {s.label} | {s.n} | {s.nrmse:.4f} | {s.nrmse_prior:.4f} | {s.rmse:.3g} | {s.rmse_prior:.3g} |")
    if not res.validation.scores:
        L.append("| (no held-out chunks) | | | | | |")
    L += ["", "Plots: `validation.png` (measured vs simulated), `residuals.png` (fit residuals / sigma).", ""]
    if res.warnings:
        L += ["## Warnings", ""] + [f"- {w}" for w in res.warnings] + [""]
    if res.notes:
        L += ["## Notes", ""] + [f"- {n}" for n in res.notes] + [""]
    return "\n".join(L)
