"""The paper's published figures (``shared/paper``: Tables 2, 3, 4 and 6), which the protocol's tables show beside
their own cells. Rows are named as :func:`~sb3_mets.experiments.tables.labels` names them (the paper writes
"ETS–MAPPO" with an en dash); Tables 3 and 4 report ETS-MAPPO alone."""

from __future__ import annotations

from sb3_mets.experiments.tables import TABLE2_METRICS, TABLE4_METRICS

__all__ = ["PAPER_TABLE2", "PAPER_TABLE3", "PAPER_TABLE4", "PAPER_TABLE6"]

#: the paper's columns: the tables' metrics without the escapes, which are ours
_T2 = tuple(m for m in TABLE2_METRICS if m != "escapes")
_T4 = tuple(m for m in TABLE4_METRICS if m != "escapes")


def _rows(metrics: tuple[str, ...], rows: dict[tuple[str, ...], tuple[float, ...]]) -> dict[tuple[str, ...], dict[str, float]]:
    return {key: dict(zip(metrics, values)) for key, values in rows.items()}


#: Table 2, "Six algorithms test results" (IQL's collisions are marked by the paper as not comparable)
PAPER_TABLE2 = _rows(
    _T2,
    {
        ("IQL",): (24.85, 0.15, 2.68, 0.55, 0.09),
        ("QMIX",): (41.95, 0.63, 18.11, 5.25, 2.43),
        ("MADDPG",): (79.73, 0.80, 18.95, 6.93, 2.18),
        ("MATD3",): (71.11, 0.78, 12.67, 7.87, 1.80),
        ("MAPPO",): (88.86, 0.82, 5.12, 7.45, 2.75),
        ("ETS-MAPPO",): (106.21, 0.89, 3.18, 9.09, 5.11),
    },
)
#: Table 3, ETS-MAPPO with longer episodes at test time (time steps)
PAPER_TABLE3 = _rows(
    _T2,
    {
        ("ETS-MAPPO", "50"): (106.21, 0.89, 3.18, 9.09, 5.11),
        ("ETS-MAPPO", "60"): (111.65, 0.96, 9.70, 9.55, 5.65),
        ("ETS-MAPPO", "80"): (124.86, 0.99, 16.20, 9.73, 7.05),
        ("ETS-MAPPO", "100"): (129.76, 1.00, 18.4, 9.82, 7.10),
    },
)
#: Table 4, ETS-MAPPO with other target numbers at test time
PAPER_TABLE4 = _rows(
    _T4,
    {
        ("ETS-MAPPO", "5"): (102.26, 0.94, 0.51, 4.55, 2.33),
        ("ETS-MAPPO", "10"): (106.21, 0.89, 0.57, 9.09, 5.11),
        ("ETS-MAPPO", "15"): (107.51, 0.92, 0.48, 13.05, 6.35),
    },
)
#: Table 6, the ablation
PAPER_TABLE6 = _rows(
    _T2,
    {
        ("MAPPO",): (88.86, 0.82, 5.12, 7.45, 2.75),
        ("STEE-MAPPO",): (109.28, 0.93, 0.36, 9.85, 3.05),
        ("GCLA-MAPPO",): (89.98, 0.77, 0.84, 8.89, 4.23),
        ("ETS-MAPPO",): (106.21, 0.89, 3.18, 9.09, 5.11),
    },
)
