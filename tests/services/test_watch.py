"""``doanet watch``'s table: one header for the estimates' dimension, heights and 3-D errors for 3-D ones."""

from __future__ import annotations

import io

from doanet.common.messages import SourceEstimate, SourceEstimates
from doanet.services.clients.watch import Table


def _estimates(dims: int, z: float) -> SourceEstimates:
    src = SourceEstimate(7, (1.0, 2.0, z), (0.01, 0, 0, 0, 0.01, 0, 0, 0, 0.01), ("a", "b", "c"), 3, 0.01, 1.0)
    return SourceEstimates("lab", 1, 1_000_000_000, dims, "ml", (src,))


def test_2d_rows_have_no_height_and_3d_rows_show_it_and_count_it_in_the_error() -> None:
    out = io.StringIO()
    table = Table(None, out)
    table.add(_estimates(2, 0.0), 1_050_000_000)
    table.add(_estimates(2, 0.0), 1_050_000_000)
    table.add(_estimates(3, 1.5), 1_050_000_000)
    lines = out.getvalue().splitlines()
    assert lines[0] == Table.header(2) and "z_m" not in lines[0] and lines[3] == Table.header(3)
    assert len(lines) == 5  # one header per dimension, not per row
    assert all(len(row.split()) == len(header.split()) for header, row in ((lines[0], lines[1]), (lines[3], lines[4])))
    assert lines[4].split()[4] == "1.50" and table.tally.count == 3


def test_summary_reports_the_track_ids_seen_on_each_source_and_ghosts() -> None:
    from doanet.services.clients.watch import Tally

    tally = Tally()
    for source, track, err in [("radio", 1, 0.1), ("walker", 2, 0.2), ("radio", 1, 0.3), ("walker", 3, 0.4),
                               ("radio", 4, 2.5)]:
        tally.add_truth(source, track, err)
    s = tally.summary()
    assert s["tracks_per_source"] == {"radio": [1], "walker": [2, 3]}
    assert s["ghost_estimates"] == 1 and s["max_error_m"] == 2.5
