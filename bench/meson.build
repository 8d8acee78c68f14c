eval_core = executable('eval-core', 'eval-core.c',
  dependencies: [cli_dep, thread_dep])
speed = executable('speed', 'speed.c', dependencies: [gsc_dep])
benchmark('speed', speed, args: ['2000'], timeout: 600)
corr = executable('corr', 'corr.c', dependencies: [cli_dep])
make_dataset = executable('make-dataset', 'make-dataset.c', dependencies: [cli_dep])
query_bench = executable('query-bench', 'query-bench.c',
  dependencies: [gsc_index_dep])
