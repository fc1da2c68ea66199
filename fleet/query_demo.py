#!/usr/bin/env python3
"""The fleet demo's queries over the Parquet dataset, in DuckDB: vehicles per site, lane and
hour (UTC), and time-headway percentiles per site and lane.

usage: query_demo.py DATASET
"""

import sys

import duckdb

VEHICLES = """
SELECT site, lane_id, hour(time_utc) AS hour_utc, count(DISTINCT recording_id || '/' || track_id) AS vehicles
FROM read_parquet('{root}/samples/*/*/*.parquet', hive_partitioning = true)
WHERE lane_id IS NOT NULL
GROUP BY ALL
ORDER BY site, hour_utc, lane_id
"""

HEADWAYS = """
SELECT site, lane_id, count(*) AS samples,
       round(quantile_cont(thw_secs, 0.10), 2) AS thw_p10_secs,
       round(quantile_cont(thw_secs, 0.50), 2) AS thw_p50_secs,
       round(quantile_cont(thw_secs, 0.90), 2) AS thw_p90_secs
FROM read_parquet('{root}/samples/*/*/*.parquet', hive_partitioning = true)
WHERE thw_secs > 0
GROUP BY ALL
ORDER BY site, lane_id
"""

RECORDINGS = """
SELECT site, date, recording_id, num_trajectories, num_samples, parameters
FROM read_parquet('{root}/recordings/*/*/*.parquet', hive_partitioning = true)
ORDER BY site, date, recording_id
"""


def main():
    root = sys.argv[1]
    con = duckdb.connect()
    con.execute("SET TimeZone = 'UTC'")
    for title, q in [
        ("recordings", RECORDINGS),
        ("vehicles per lane and hour (UTC)", VEHICLES),
        ("time headway percentiles (samples with a preceding vehicle)", HEADWAYS),
    ]:
        print(f"-- {title}")
        print(q.format(root="<dataset>").strip())
        print(con.sql(q.format(root=root)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
