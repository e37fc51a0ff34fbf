#!/usr/bin/env python3
"""When an issue adds columns or rows to an output, the contract is that every old value
stays: compare two Parquet files column by column and row by row (summary and paired rows
matched on their keys), and say what is new.

    python3 benches/contract_columns.py OLD.parquet NEW.parquet

Prints one line: `same values` (plus the new columns and rows) or the first difference,
and exits 1 on a difference. Needs pyarrow.
"""
import sys

import pyarrow.parquet as pq


def main(old_path, new_path):
    old, new = pq.read_table(old_path), pq.read_table(new_path)
    missing = [c for c in old.column_names if c not in new.column_names]
    if missing:
        print(f"DIFFERS: columns gone: {missing}")
        return 1
    keys = [k for k in ("controller", "metric") if k in old.column_names and "run" not in old.column_names]
    if keys:
        # summary / paired: rows keyed by (controller, metric)
        def rows(t):
            d = t.to_pydict()
            return {tuple(d[k][i] for k in keys): {c: d[c][i] for c in d} for i in range(t.num_rows)}

        o, n = rows(old), rows(new)
        gone = [k for k in o if k not in n]
        if gone:
            print(f"DIFFERS: rows gone: {gone[:5]}")
            return 1
        for k, row in o.items():
            for c, v in row.items():
                if repr(n[k][c]) != repr(v):
                    print(f"DIFFERS: row {k} column {c}: {v!r} -> {n[k][c]!r}")
                    return 1
        new_rows = len(n) - len(o)
    else:
        if old.num_rows != new.num_rows:
            print(f"DIFFERS: {old.num_rows} rows -> {new.num_rows}")
            return 1
        for c in old.column_names:
            a, b = old.column(c).to_pylist(), new.column(c).to_pylist()
            if [repr(x) for x in a] != [repr(x) for x in b]:
                i = next(i for i, (x, y) in enumerate(zip(a, b)) if repr(x) != repr(y))
                print(f"DIFFERS: column {c} row {i}: {a[i]!r} -> {b[i]!r}")
                return 1
        new_rows = 0
    added = [c for c in new.column_names if c not in old.column_names]
    print(f"same values; new columns {added}; new rows {new_rows}")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
