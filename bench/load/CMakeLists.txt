# bench/load smoke (label bench-smoke): 8 devices behind 2 gateways for 10 s with loose bounds (about 3x the
# release figures, and room for the ASan build of the ci preset), exact counts at the end.
rams_python_bench_smoke(load_smoke 240 load.py
  --devices 8 --gateways 2 --seconds 10 --min-rate 260 --max-p99-ms 1500 --max-server-rss-mib 600)
