"""Campaign plots of a release-time sweep (issue 26 saw single and double releases mixed and
mislabelled: `--vary PayloadRelease.t_release_left=150,200 --vary PayloadRelease.t_release_right=150,200`
puts the left store, the right one and both together into release slot 1)."""

from __future__ import annotations

import numpy as np
from vtol_cosim.campaign import plots
from vtol_cosim.campaign.spec import Variation

LEFT, RIGHT = "PayloadRelease.t_release_left", "PayloadRelease.t_release_right"


def sweep() -> list[dict]:
    """The four flights of the sweep (runs.parquet's rows as dicts), each release's excursion a code
    of what it dropped and when."""
    rows = []
    for left in (150.0, 200.0):
        for right in (150.0, 200.0):
            releases = sorted({left: [], right: []}.keys())
            dropped = {
                t: [n for n, at in (("t_release_left", left), ("t_release_right", right)) if at == t]
                for t in releases
            }
            row = {LEFT: left, RIGHT: right, "status": "ok", "outcome": "ok"}
            for slot, t in enumerate(releases, start=1):
                stores = "+".join(dropped[t])
                code = {"t_release_left": 1.0, "t_release_right": 2.0, "t_release_left+t_release_right": 3.0}[
                    stores
                ]
                row |= {
                    f"release{slot}_stores": stores,
                    f"release{slot}_time": t,
                    f"release{slot}_excursion": code + t / 1000,
                }
            for slot in range(len(releases) + 1, 3):
                row |= {
                    f"release{slot}_stores": None,
                    f"release{slot}_time": None,
                    f"release{slot}_excursion": None,
                }
            rows.append(row)
    return rows


def test_each_kind_of_release_is_its_own_group_with_its_own_label(tmp_path, monkeypatch):
    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: figures.append(fig) or path)
    plots.excursion_by_release(sweep(), 2, tmp_path)
    plots.excursion_against(sweep(), Variation.parse(f"{LEFT}=150,200"), "s", 2, tmp_path)
    (ax,), against = figures[0].axes, figures[1].axes
    labels = [t.get_text().replace("\n", " ") for t in ax.get_xticklabels()]
    assert labels == ["left (150-200 s)", "right (150-200 s)", "both left + right (150-200 s)"]
    points = [line.get_ydata() for line in ax.get_lines()[::2]]  # every flight's point, then the mean bar
    assert [sorted(np.floor(p).astype(int).tolist()) for p in points] == [[1, 1], [2, 2], [3, 3]]
    assert [a.get_title() for a in against] == labels


def test_the_printed_figures_group_the_releases_alike(capsys):
    import pyarrow as pa
    from vtol_cosim.campaign.cli import _print_excursions

    _print_excursions(pa.Table.from_pylist(sweep()), 2)
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0].strip() for line in lines] == [
        "release of left (150-200 s)",
        "release of right (150-200 s)",
        "release of both left + right (150-200 s)",
    ]
    assert lines[2].endswith("mean 3.175 m, min 3.150, max 3.200 over 2 flights")
