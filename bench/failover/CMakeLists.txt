# bench/failover smoke (label bench-smoke): 2 kill -9 rounds with a loose bound (the target is 5 s; 10 s leaves room
# for the ASan build of the ci preset on a loaded 2-core machine), exact counts at the end.
rams_python_bench_smoke(failover_smoke 150 failover.py --devices 2 --rounds 2 --max-streaming-s 10)
