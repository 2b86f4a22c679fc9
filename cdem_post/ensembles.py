"""Ensembles of runs over packing seeds: every member's structures measured on Dask, their spread,
faults matched across members, pictures and a page; and two ensembles compared (docs/ENSEMBLES.md).

``cdem-post ensemble DIR [--increment last|all] --out OUT`` (:func:`ensemble`) measures every run
folder in DIR (``cdem-engine ensemble`` writes them as ``DIR/seed<N>``; a sweep that varies ``seed``
with other keys gives one ensemble per set-up, the members grouped by their runtime files without
the seed) and writes to OUT:

- ``members.csv``: one row per member (set-up, seed, path, increments);
- ``measures.csv``: one row per member and increment: the measures of
  :data:`cdem_post.analysis.ensemble.MEASURES`;
- ``summary.csv``: per set-up, increment number and measure: N, mean, sd, min, max and the 95 %
  bootstrap interval of the mean;
- ``member_faults.csv``: every member's faults with the ensemble fault they belong to;
- ``faults.csv``: per set-up, increment and ensemble fault: in how many members it appears, its
  frequency, and the statistics of its top, dip, throw and heave;
- ``ensemble.png`` (``ensemble_<setup>.png`` for each of several set-ups): every member's fault
  traces over the fraction of members whose γmax localises there, with the horizons' envelopes (the
  last increment); with ``--increment all`` ``measures.png`` (``measures_<setup>.png``): the main
  measures against displacement, mean and range;
- ``index.html``: the ensemble report (the tables and pictures).

``cdem-post compare-ensembles A B --out OUT`` (:func:`compare_ensembles`) writes ``comparison.csv``,
``comparison.png`` and ``index.html``: each measure's B − A at the largest displacement both reach.
"""

from __future__ import annotations

import html
import os
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from cdem_post.analysis import ensemble as es
from cdem_post.errors import CdemInputError
from cdem_post.shared.defaults import DEFAULT_LAG

ENSEMBLE_TABLES = ("members.csv", "measures.csv", "summary.csv", "member_faults.csv", "faults.csv")
#: the measures drawn against displacement and shown first on the page
MAIN_MEASURES = ("faults", "normal_dip_deg", "reverse_dip_deg", "max_throw_m", "zone_width_m", "graben_width_m",
                 "thrust_spacing_m", "taper_deg", "localised_fraction")
#: runtime keys that differ between members of one set-up without making them different set-ups
SEED_KEYS = ("seed",)


@dataclass
class MemberResult:
    """What one member's task returns: its measures and faults, and what the pictures need."""

    name: str
    path: str
    seed: float
    setup: str
    measures: pd.DataFrame
    faults: pd.DataFrame  # FAULT_COLUMNS, no geometry
    traces: dict  # (number, fault) -> (n, 2) array, m
    horizons: pd.DataFrame
    localised: dict  # number -> Localised
    notes: list[str] = field(default_factory=list)


@dataclass
class EnsembleResult:
    """The tables of :func:`ensemble` (module docstring) and the members' results."""

    members: pd.DataFrame
    measures: pd.DataFrame
    summary: pd.DataFrame
    member_faults: pd.DataFrame
    faults: pd.DataFrame
    results: list[MemberResult]
    outputs: list[str] = field(default_factory=list)


def _runtime(path: str) -> dict:
    from cdem_post.readers.parameters import read_key_values
    from cdem_post.shared.runfolder import RUNTIME_FILE

    f = os.path.join(path, RUNTIME_FILE)
    return {k: str(v) for k, v in read_key_values(f).items()} if os.path.isfile(f) else {}


def find_members(paths) -> pd.DataFrame:
    """The run folders of an ensemble (or of several set-ups × seeds): ``member, path, seed, setup``.

    Members are grouped into set-ups by their runtime files without the seed; a set-up is named by
    the keys in which it differs from the others (``ensemble`` when there is one)."""
    from cdem_post.shared.runfolder import find_runs

    runs = find_runs(paths if isinstance(paths, (list, tuple)) else [paths])
    runtimes = [_runtime(p) for p in runs]
    keys = sorted({k for r in runtimes for k in r} - set(SEED_KEYS))
    varying = [k for k in keys if len({r.get(k) for r in runtimes}) > 1]
    rows = []
    for p, r in zip(runs, runtimes):
        setup = ",".join(f"{k}={r.get(k, '')}" for k in varying) or "ensemble"
        try:
            seed = float(r.get("seed", "nan"))
        except ValueError:
            seed = np.nan
        rows.append({"member": os.path.basename(p), "path": p, "seed": seed, "setup": setup})
    table = pd.DataFrame(rows)
    if table["member"].duplicated().any():  # folders of one name in different parents
        table["member"] = [os.path.relpath(p, os.path.commonpath(runs)) for p in runs]
    counts = table["setup"].value_counts()
    if (counts < 2).any():
        lone = ", ".join(counts[counts < 2].index)
        raise CdemInputError(f"set-up(s) {lone} have a single member; an ensemble needs two or more runs of one "
                             "set-up over different seeds (cdem-engine ensemble RUNTIME --seeds 1-8)",
                             os.fspath(paths[0] if isinstance(paths, (list, tuple)) else paths))
    return table.sort_values(["setup", "seed", "member"]).reset_index(drop=True)


def member_task(name: str, path: str, seed: float, setup: str, increment: str, lag: int) -> MemberResult:
    """One Dask task: the structure analysis of one member (:func:`cdem_post.analysis.structure`)."""
    from cdem_post.analysis.structures import StructureRules, structure
    from cdem_post.run import open_run
    from cdem_post.shared.threads import use_threads

    use_threads(1)
    run = open_run(path)
    rules = StructureRules()
    result = structure(run, increment, lag=lag, rules=rules, progress=False)
    areas = {}
    for i in result.structure["increment"]:
        inc = run[int(i)]
        free = inc.present & ~inc.is_wall
        areas[int(i)] = float(np.pi * np.sum(inc.radius[free] ** 2))
    measures = es.member_measures(result, rules.flat_dip_deg, areas)
    faults = result.faults
    traces = {(int(r["number"]), int(r["fault"])): np.asarray(r["geometry"].coords) for _, r in faults.iterrows()}
    number_of = dict(zip(result.structure["increment"], result.structure["number"]))
    horizons = result.horizons.assign(number=result.horizons["increment"].map(number_of))
    localised = {int(number_of[k]): v for k, v in result.localised.items()}
    return MemberResult(name, path, seed, setup, measures, faults.drop(columns="geometry"), traces, horizons,
                        localised, list(result.notes))


def _gate_m(results: list[MemberResult]) -> float:
    """The distance within which two members' faults are one: a fifth of the layers' thickness."""
    tops = [r.horizons["y_m"] for r in results if len(r.horizons)]
    if not tops:
        return np.inf
    return 0.2 * float(np.median([t.max() - t.min() for t in tops]))


def ensemble(path, increment: str = "last", out=None, lag: int = DEFAULT_LAG, scheduler: str | None = None,
             workers: int | None = None, client=None, progress: bool | None = None) -> EnsembleResult:
    """Measure an ensemble's members and their spread (module docstring); writes OUT when given.

    Parameters
    ----------
    path : path-like or list
        A folder of run folders (``cdem-engine ensemble``'s ``--out``), or run folders.
    increment : "last" or "all"
        The members' last increment, or every increment (the figures against displacement).
    out : path-like, optional
        Where to write the tables, pictures and page.
    scheduler, workers, client
        A Dask scheduler's address, a LocalCluster's worker count, or a client to use.
    """
    from cdem_post.analysis import kernels_compiled
    from cdem_post.shared.cluster import close_client, completed, make_client
    from cdem_post.shared.progress import tracked

    if increment not in ("last", "all"):
        raise CdemInputError(f"--increment {increment!r}: expected last or all")
    members = find_members(path)
    own = client is None
    if own:
        client = make_client(scheduler, workers, 1)
    results = []
    try:
        jobs = [(r.member, r.path, r.seed, r.setup, increment, lag) for r in members.itertuples()]
        done = completed(client, member_task, jobs, first_here=own and not scheduler and not kernels_compiled())
        for _, result in tracked(done, len(jobs), "ensemble", "member", progress):
            results.append(result)
    finally:
        if own:
            close_client(client)
    order = {m: k for k, m in enumerate(members["member"])}
    results.sort(key=lambda r: order[r.name])
    res = _tables(members, results)
    if out is not None:
        res.outputs = write_ensemble(res, out)
    return res


def _common_numbers(results: list[MemberResult]) -> dict:
    """Per set-up, the increment numbers that every member has."""
    out = {}
    for setup in dict.fromkeys(r.setup for r in results):
        sets = [set(r.measures["number"]) for r in results if r.setup == setup]
        out[setup] = sorted(set.intersection(*sets))
    return out


def _tables(members: pd.DataFrame, results: list[MemberResult]) -> EnsembleResult:
    numbers = _common_numbers(results)
    measures = pd.concat([r.measures.assign(member=r.name, setup=r.setup, seed=r.seed) for r in results],
                         ignore_index=True)
    measures = measures[[n in numbers[s] for s, n in zip(measures["setup"], measures["number"])]]
    measures = measures[["setup", "member", "seed", *[c for c in measures.columns if c not in ("setup", "member", "seed")]]]
    disp = measures.groupby(["setup", "number"])["displacement_m"].mean()
    summary = es.summary_table(measures.drop(columns="displacement_m"), ["setup", "number"])
    summary.insert(2, "displacement_m", [disp[(s, n)] for s, n in zip(summary["setup"], summary["number"])])
    member_faults, fault_stats = [], []
    for setup, nums in numbers.items():
        group = [r for r in results if r.setup == setup]
        gate = _gate_m(group)
        for n in nums:
            f = pd.concat([r.faults[r.faults["number"] == n].assign(member=r.name, setup=setup) for r in group],
                          ignore_index=True)
            if f.empty:
                continue
            f["ensemble_fault"] = es.match_faults(f, gate).to_numpy()
            member_faults.append(f)
            stats = es.fault_statistics(f, len(group))
            stats.insert(0, "setup", setup)
            stats.insert(1, "number", n)
            stats.insert(2, "displacement_m", disp[(setup, n)])
            fault_stats.append(stats)
    mf = pd.concat(member_faults, ignore_index=True) if member_faults else pd.DataFrame()
    if len(mf):
        mf = mf[["setup", "member", "number", "displacement_m", "ensemble_fault",
                 *[c for c in mf.columns if c not in ("setup", "member", "number", "displacement_m", "ensemble_fault")]]]
    fs = pd.concat(fault_stats, ignore_index=True) if fault_stats else pd.DataFrame()
    counts = {r.name: len(r.measures) for r in results}
    members = members.assign(increments=members["member"].map(counts))
    return EnsembleResult(members, measures.reset_index(drop=True), summary, mf, fs, results)


def _label(path) -> str:
    """An ensemble's name on a picture: its folder's, or its parent's for ``DIR/ensemble``."""
    folder = os.path.abspath(path)
    name = os.path.basename(folder)
    return os.path.basename(os.path.dirname(folder)) if name == "ensemble" else name


def _picture(kind: str, setup: str) -> str:
    """``ensemble.png`` for the one set-up of an ensemble, ``ensemble_<setup>.png`` for one of several."""
    import re

    return f"{kind}.png" if setup == "ensemble" else f"{kind}_{re.sub(r'[^A-Za-z0-9._+-]', '_', setup)[:80]}.png"


def write_ensemble(res: EnsembleResult, out) -> list[str]:
    """Write the tables, the pictures and the page of an ensemble (module docstring); returns the paths."""
    from cdem_post.render.ensemble import draw_ensemble, draw_measures
    from cdem_post.shared.files import write_csv

    out = os.path.abspath(out)  # every path it returns (and the CLI prints) absolute, as write_csv's are
    os.makedirs(out, exist_ok=True)
    paths = [write_csv(df, os.path.join(out, name)) for df, name in
             zip((res.members, res.measures, res.summary, res.member_faults, res.faults), ENSEMBLE_TABLES)]
    pictures = {}
    for setup in res.members["setup"].unique():
        group = [r for r in res.results if r.setup == setup]
        nums = sorted(res.measures.loc[res.measures["setup"] == setup, "number"].unique())
        if not nums:
            continue
        last = int(nums[-1])
        mf = res.member_faults
        ids = mf[(mf["setup"] == setup) & (mf["number"] == last)] if len(mf) else mf
        pic = os.path.join(out, _picture("ensemble", setup))
        draw_ensemble(group, last, ids, pic, title=f"{setup}: {len(group)} members, increment {last}")
        pictures[setup] = [pic]
        if len(nums) > 1:
            mp = os.path.join(out, _picture("measures", setup))
            draw_measures(res.summary[res.summary["setup"] == setup], MAIN_MEASURES, mp, title=setup)
            pictures[setup].append(mp)
        paths += pictures[setup]
    paths.append(_write_page(res, out, pictures))
    return paths


def format_value(v, unit="") -> str:
    """A figure as the ensemble pages and tables print it: 1,234 / 12.3 / 1.23, '–' for none."""
    if not np.isfinite(v):
        return "–"
    a = abs(v)
    s = f"{v:,.0f}" if a >= 100 else f"{v:.1f}" if a >= 10 else f"{v:.2f}"
    return s + unit


def _summary_html(summary: pd.DataFrame) -> str:
    rows = []
    for _, r in summary.iterrows():
        if r["n"] == 0:
            continue
        rows.append(f"<tr><td>{html.escape(r['measure'])}</td><td>{int(r['n'])}</td><td>{format_value(r['mean'])} ± "
                    f"{format_value(r['sd'])}</td><td>[{format_value(r['ci_low'])}, {format_value(r['ci_high'])}]</td>"
                    f"<td>{format_value(r['min'])} – {format_value(r['max'])}</td></tr>")
    return ("<table><tr><th>measure</th><th>N</th><th>mean ± sd</th><th>95 % interval of the mean</th>"
            "<th>range</th></tr>" + "".join(rows) + "</table>")


def _faults_html(faults: pd.DataFrame) -> str:
    rows = []
    for _, r in faults.sort_values("ensemble_fault").iterrows():
        rows.append(f"<tr><td>E{int(r['ensemble_fault'])}</td><td>{int(r['members'])} ({r['frequency']:.0%})</td>"
                    f"<td>{html.escape(str(r['sense']))}, to {html.escape(str(r['dips_towards']))}</td>"
                    f"<td>{format_value(r['x_top_m_mean'])} ± {format_value(r['x_top_m_sd'])}</td>"
                    f"<td>{format_value(r['dip_deg_mean'])} ± {format_value(r['dip_deg_sd'])}°</td>"
                    f"<td>{format_value(r['throw_m_mean'])} ± {format_value(r['throw_m_sd'])}</td>"
                    f"<td>{format_value(r['heave_m_mean'])} ± {format_value(r['heave_m_sd'])}</td></tr>")
    return ("<table><tr><th>fault</th><th>members</th><th>kind</th><th>top x (m)</th><th>dip</th><th>throw (m)</th>"
            "<th>heave (m)</th></tr>" + "".join(rows) + "</table>")


PAGE_STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto}img{max-width:100%}"
              "td,th{padding:2px 8px;text-align:left}table{border-collapse:collapse;margin:1em 0}"
              "tr:nth-child(even){background:#f3f3f3}")


def _write_page(res: EnsembleResult, out: str, pictures: dict) -> str:
    from cdem_post.shared.files import atomic_write

    parts = [f"<h1>Ensemble report</h1><p>{len(res.members)} members in {res.members['setup'].nunique()} set-up(s). "
             "Each measure's mean, standard deviation, 95 % percentile-bootstrap interval of the mean and range "
             "over the members at the same increment (docs/ENSEMBLES.md).</p>"]
    for setup in res.members["setup"].unique():
        m = res.members[res.members["setup"] == setup]
        nums = res.summary.loc[res.summary["setup"] == setup, "number"]
        parts.append(f"<h2>{html.escape(setup)}</h2><p>Members: "
                     + ", ".join(f"{html.escape(n)} (seed {s:g})" for n, s in zip(m["member"], m["seed"])) + "</p>")
        if nums.empty:
            continue
        last = nums.max()
        s = res.summary[(res.summary["setup"] == setup) & (res.summary["number"] == last)]
        disp = s["displacement_m"].iloc[0] if len(s) else np.nan
        parts.append(f"<h3>Increment {int(last)} (boundary displacement {format_value(disp, ' m')})</h3>")
        for pic in pictures.get(setup, []):
            parts.append(f'<figure><img src="{html.escape(os.path.basename(pic))}"></figure>')
        parts.append(_summary_html(s))
        f = res.faults
        f = f[(f["setup"] == setup) & (f["number"] == last)] if len(f) else f
        if len(f):
            parts.append("<h3>Faults matched across members</h3>" + _faults_html(f))
    parts.append("<p>Tables: " + ", ".join(f'<a href="{t}">{t}</a>' for t in ENSEMBLE_TABLES) + "</p>")
    return atomic_write(os.path.join(out, "index.html"),
                        f"<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>cdem ensemble</title>"
                        f"<style>{PAGE_STYLE}</style></head><body>{''.join(parts)}</body></html>\n")


@dataclass
class Standing:
    """Where one member stands in its written ensemble (:func:`member_standing`)."""

    folder: str  # the ensemble's output folder
    setup: str
    members: int
    number: int  # the increment number compared (the last all members have)
    displacement_m: float
    measures: pd.DataFrame  # measure, value, n, mean, sd, ci_low, ci_high, min, max, z
    faults: pd.DataFrame  # this member's faults there: fault, ensemble_fault, members, frequency, dip, throw
    picture: str | None  # the ensemble's picture of that set-up, when written


def _read_table(path: str) -> pd.DataFrame:
    try:
        return pd.read_csv(path)
    except pd.errors.EmptyDataError:
        return pd.DataFrame()


def find_ensemble_output(run_path) -> str | None:
    """The written ensemble (``cdem-post ensemble``'s default ``--out``, ``DIR/ensemble``) that holds
    the run folder ``run_path`` as a member, if there is one."""
    folder = os.path.join(os.path.dirname(os.path.abspath(run_path)), "ensemble")
    table = os.path.join(folder, "members.csv")
    if not os.path.isfile(table):
        return None
    paths = pd.read_csv(table)["path"].map(lambda p: os.path.realpath(str(p)))
    return folder if os.path.realpath(run_path) in set(paths) else None


def member_standing(folder, run_path) -> Standing:
    """This run's measures beside its ensemble's spread at the last increment every member has: its
    value, the ensemble's N, mean, sd, 95 % interval and range, and z = (value − mean) / sd; its faults
    with the ensemble fault each belongs to and in how many members that fault appears."""
    folder = os.fspath(folder)
    tables = {name: os.path.join(folder, name) for name in ENSEMBLE_TABLES}
    missing = [n for n, f in tables.items() if not os.path.isfile(f)]
    if missing:
        raise CdemInputError(f"is not a written ensemble ({', '.join(missing)} missing): write one with "
                             "'cdem-post ensemble DIR --out OUT'", folder)
    members = pd.read_csv(tables["members.csv"])
    real = os.path.realpath(run_path)
    row = members[members["path"].map(lambda p: os.path.realpath(str(p))) == real]
    if row.empty:
        raise CdemInputError(f"the run {run_path} is not one of this ensemble's {len(members)} members", folder)
    member, setup = str(row["member"].iloc[0]), str(row["setup"].iloc[0])
    measures = pd.read_csv(tables["measures.csv"])
    mine = measures[(measures["member"] == member) & (measures["setup"] == setup)]
    if mine.empty:
        raise CdemInputError(f"member {member} has no measured increment in measures.csv", folder)
    number = int(mine["number"].max())
    summary = pd.read_csv(tables["summary.csv"])
    s = summary[(summary["setup"] == setup) & (summary["number"] == number)].set_index("measure")
    value = mine[mine["number"] == number].iloc[0]
    rows = []
    for m in es.MEASURES:
        if m not in s.index:
            continue
        r = s.loc[m]
        v = float(value[m]) if m in value.index else np.nan
        z = (v - r["mean"]) / r["sd"] if np.isfinite(v) and r["sd"] > 0 else np.nan
        rows.append({"measure": m, "value": v, **{k: r[k] for k in es.SUMMARY}, "z": z})
    faults = pd.DataFrame()
    mf, fs = _read_table(tables["member_faults.csv"]), _read_table(tables["faults.csv"])
    if len(mf) and len(fs):  # no fault in any member writes empty tables
        mf = mf[(mf["member"] == member) & (mf["setup"] == setup) & (mf["number"] == number)]
        fs = fs[(fs["setup"] == setup) & (fs["number"] == number)][["ensemble_fault", "members", "frequency"]]
        faults = mf[["fault", "ensemble_fault", "sense", "dips_towards", "x_top_m", "dip_deg", "throw_m"]].merge(
            fs, on="ensemble_fault", how="left")
    picture = os.path.join(folder, _picture("ensemble", setup))
    return Standing(folder, setup, len(members[members["setup"] == setup]), number,
                    float(value["displacement_m"]), pd.DataFrame(rows), faults,
                    picture if os.path.isfile(picture) else None)


def load_ensemble(path, progress: bool | None = None) -> tuple[pd.DataFrame, str]:
    """The per-member measures of an ensemble: from ``cdem-post ensemble``'s output (its
    ``measures.csv``, in ``path`` or in ``path/ensemble``), else analysed now (the last increment). Returns (measures, set-up name)."""
    path = os.fspath(path)
    tables = [os.path.join(path, "measures.csv"), os.path.join(path, "ensemble", "measures.csv")]
    written = [t for t in tables if os.path.isfile(t)]
    if written:
        measures = pd.read_csv(written[0], keep_default_na=True)
    else:
        measures = ensemble(path, progress=progress).measures
    setups = measures["setup"].unique()
    if len(setups) != 1:
        raise CdemInputError(f"holds {len(setups)} set-ups ({', '.join(map(str, setups))}); compare one set-up "
                             "with another (a folder of one set-up's seeds)", path)
    return measures, str(setups[0])


def _at_displacement(measures: pd.DataFrame, d: float) -> tuple[pd.DataFrame, float]:
    disp = measures.groupby("number")["displacement_m"].mean()
    number = (disp - d).abs().idxmin()
    return measures[measures["number"] == number], float(disp[number])


def parse_expectations(items) -> dict[str, str]:
    """``MEASURE=less|greater`` items (``--expect``) as a dict, each measure checked."""
    out = {}
    for item in items or ():
        measure, sep, direction = str(item).partition("=")
        measure, direction = measure.strip(), direction.strip()
        if not sep or measure not in es.MEASURES or direction not in ("less", "greater"):
            raise CdemInputError(f"--expect {item!r}: expected MEASURE=less or MEASURE=greater (B than A), MEASURE "
                                 f"one of {', '.join(es.MEASURES)}")
        out[measure] = direction
    return out


def compare_ensembles(a, b, out=None, seed: int = 0, progress: bool | None = None,
                      expect: dict[str, str] | None = None) -> pd.DataFrame:
    """Each measure's B − A at the largest boundary displacement both ensembles reach (module
    docstring; :func:`cdem_post.analysis.ensemble.difference`); writes OUT when given.

    ``expect`` maps a measure to the direction a statement gives it ("less": B below A, "greater"):
    that measure is tested one-sided (its ``alternative`` column) and "differs" only in that direction.
    """
    expect = expect or {}
    ma, name_a = load_ensemble(a, progress)
    mb, name_b = load_ensemble(b, progress)
    d = min(ma["displacement_m"].max(), mb["displacement_m"].max())
    at_a, da = _at_displacement(ma, d)
    at_b, db = _at_displacement(mb, d)
    rows = []
    for m in es.MEASURES:
        alternative = expect.get(m, "two-sided")
        r = es.difference(at_a[m], at_b[m], seed, alternative=alternative)
        rows.append({"measure": m, "displacement_a_m": da, "displacement_b_m": db, "alternative": alternative, **r})
    table = pd.DataFrame(rows)
    if out is not None:
        from cdem_post.render.ensemble import draw_comparison
        from cdem_post.shared.files import atomic_write, write_csv

        out = os.fspath(out)
        os.makedirs(out, exist_ok=True)
        write_csv(table, os.path.join(out, "comparison.csv"))
        label_a, label_b = _label(a), _label(b)
        draw_comparison(table, os.path.join(out, "comparison.png"), f"{label_b} − {label_a}")
        rows_html = "".join(
            f"<tr><td>{html.escape(r['measure'])}</td><td>{r['n_a']}</td><td>{format_value(r['mean_a'])}</td><td>{r['n_b']}</td>"
            f"<td>{format_value(r['mean_b'])}</td><td>{format_value(r['difference'])}</td><td>[{format_value(r['ci_low'])}, "
            f"{format_value(r['ci_high'])}]</td><td>{format_value(r['p_value'])}{'' if r['alternative'] == 'two-sided' else ' (' + r['alternative'] + ', one-sided)'}"
            f"</td><td>{'differs' if r['differs'] else ''}</td></tr>"
            for _, r in table.iterrows() if r["n_a"] and r["n_b"])
        atomic_write(os.path.join(out, "index.html"), f"""<!doctype html><html lang="en"><head><meta charset="utf-8">
<title>cdem ensembles compared</title><style>{PAGE_STYLE}</style></head><body>
<h1>{html.escape(label_b)} − {html.escape(label_a)}</h1><p>A: {html.escape(os.path.abspath(a))} ({html.escape(name_a)}),
at a boundary displacement of {format_value(da, ' m')}; B: {html.escape(os.path.abspath(b))} ({html.escape(name_b)}), at
{format_value(db, ' m')}. The difference of the means with its 95 % bootstrap interval and the permutation test's p-value;
"differs" where the interval excludes zero and p ≤ {es.ALPHA}; a measure with a stated direction ("less",
"greater") is tested one-sided (docs/ENSEMBLES.md).</p>
<figure><img src="comparison.png"></figure><table><tr><th>measure</th><th>N A</th><th>mean A</th><th>N B</th>
<th>mean B</th><th>B − A</th><th>95 % interval</th><th>p</th><th></th></tr>{rows_html}</table>
<p><a href="comparison.csv">comparison.csv</a></p></body></html>
""")
    return table
