# bench/scale smoke (label bench-smoke, ci preset, ASan binaries), on ctest's PostgreSQL and NATS fixtures: one
# round of ingest with two instances on one PostgreSQL database against one (2 s each, alternated), and one kill -9
# with both instances live; fails when two instances ingest below scale.py's SMOKE_TWO_VS_ONE times one, the
# failover takes more than SMOKE_FAILOVER_S, or any count is not exact. bench/scale/run for the figures.
rams_python_bench_smoke(scale_smoke 120 scale.py --smoke --rounds 1 --ingest-seconds 2 --failover-rounds 1
  --postgres "postgresql:///postgres?host=${RAMS_PG_TEST_CLUSTER}&user=rams" --nats-cluster ${RAMS_NATS_TEST_CLUSTER})
set_tests_properties(bench.scale_smoke PROPERTIES FIXTURES_REQUIRED "pg_cluster;nats_cluster")
