eval_core = executable('eval-core', 'eval-core.c',
  dependencies: [cli_dep])
speed = executable('speed', 'speed.c', dependencies: [gsc_static_dep, gen_dep])
benchmark('speed', speed, args: ['2000'], timeout: 600)
corr = executable('corr', 'corr.c', dependencies: [cli_dep])
make_dataset = executable('make-dataset', 'make-dataset.c', dependencies: [cli_dep])
query_bench = executable('query-bench', 'query-bench.c',
  dependencies: [gsc_index_dep])
assign_speed = executable('assign-speed', 'assign-speed.c',
  dependencies: [gsc_static_dep, gen_dep])
benchmark('assign-speed', assign_speed, timeout: 600)
articulated = executable('articulated', 'articulated.c', dependencies: [cli_dep])
rerank = executable('rerank', 'rerank.c', dependencies: [gsc_dep])
pool_explore = executable('pool-explore', 'pool-explore.c',
  dependencies: [gsc_index_dep])
