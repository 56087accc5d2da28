"""Tables read from a sweep's ``sweep.csv``: the methods of each cell side by side."""

from __future__ import annotations

import numpy as np
import pandas as pd


def methods_side_by_side(table: pd.DataFrame, metric: str = "performance_index") -> pd.DataFrame:
    """One row per cell: the swept keys, ``metric`` of each method and each later method's relative difference.

    Parameters
    ----------
    table : DataFrame
        ``sweep.csv`` (one row per cell and method).

    Returns
    -------
    DataFrame
        Columns ``cell`` (``sample``), the swept keys, ``<metric>[<method>]`` per method in the
        order of ``table``, then ``relative_difference[<method>]`` = ``(m - first) / first`` per
        later method; NaN where either row is not complete.
    """
    methods = list(dict.fromkeys(table["method"]))
    index = [c for c in table.columns[: list(table.columns).index("method")]]
    values = pd.to_numeric(table[metric], errors="coerce").where(table["status"] == "complete")
    rows = []
    for _, group in table.groupby("cell", sort=False):
        row = group.iloc[0][index].to_dict()
        by_method = dict(zip(group["method"], values[group.index]))
        row.update({f"{metric}[{m}]": by_method.get(m, np.nan) for m in methods})
        first = by_method.get(methods[0], np.nan)
        for m in methods[1:]:
            row[f"relative_difference[{m}]"] = (by_method.get(m, np.nan) - first) / first
        rows.append(row)
    return pd.DataFrame(rows)
