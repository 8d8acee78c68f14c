test_args = ['-DGSC_SOURCE_ROOT="' + meson.project_source_root() + '"']

unit_tests = [
  'contour',
  'image',
  'curvature',
  'desc',
  'match',
  'shapegen',
  'assign',
  'retrieval',
]
foreach t : unit_tests
  exe = executable('test-' + t, 'test-' + t + '.c',
    c_args: test_args,
    dependencies: [gsc_static_dep, gen_dep])
  test(t, exe, suite: 'unit', timeout: 120)
endforeach

test('cli', find_program('test-cli.sh'),
  args: [meson.project_build_root(), meson.project_source_root()],
  suite: 'cli', timeout: 300)

# Retrieval on the shared Kimia data, a regression floor for the defaults
# (the measured figures are in README "Results"); skipped without the data.
data_dir = meson.project_source_root() / '..' / 'shared' / 'data'
test('kimia99', eval_core, args: ['--expect-min', '967', '--expect-min-rerank', '988',
  data_dir / 'kimia99'], suite: 'data', timeout: 300)
test('kimia216', eval_core, args: ['--expect-min', '2300', '--expect-min-rerank', '2370',
  data_dir / 'kimia216'], suite: 'data', timeout: 300)

# In a sanitizer build (tests/sanitize.sh makes one): every report fatal.
add_test_setup('asan',
  env: ['ASAN_OPTIONS=abort_on_error=1:detect_leaks=1:strict_string_checks=1',
    'UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1',
    'LSAN_OPTIONS=suppressions=' + meson.current_source_dir() / 'lsan.supp'])

add_test_setup('valgrind',
  exe_wrapper: ['valgrind', '--error-exitcode=99', '--leak-check=full',
    '--errors-for-leak-kinds=definite', '-q',
    '--suppressions=' + meson.current_source_dir() / 'flann.supp'],
  # python3 itself under valgrind takes over 15 minutes for the suite.
  exclude_suites: ['python'],
  timeout_multiplier: 20)

sqlrun = executable('sqlrun', 'sqlrun.c', dependencies: [sqlite_dep])
shard_of = executable('shard-of', 'shard-of.c', dependencies: [gsc_index_dep])
test('index-cli', find_program('test-index-cli.sh'),
  args: [meson.project_build_root(), meson.project_source_root()],
  depends: [sqlrun, gsc_index_exe, gsc_query, gsc_gen],
  suite: 'cli', timeout: 300)
# Sharded stores (issue 11): gsc-index shard and build --shard.
test('shard', find_program('test-shard.sh'),
  args: [meson.project_build_root(), meson.project_source_root()],
  depends: [sqlrun, shard_of, gsc_index_exe, gsc_query, gsc_gen],
  suite: 'cli', timeout: 300)
# Issue 10's command-line habits: default store, --version, -, --quiet,
# batches of queries, the matrix for NumPy.
test('habits', find_program('test-habits.sh'),
  args: [meson.project_build_root(), meson.project_source_root()],
  depends: [gsc_index_exe, gsc_query, gsc_gen, gsc_match, gsc_serve],
  suite: 'cli', timeout: 300)
# Bash completion and the man pages.
test('completion', find_program('test-completion.sh'),
  args: [meson.project_build_root(), meson.project_source_root()],
  depends: [gsc_index_exe, gsc_query, gsc_gen, gsc_match] + man_pages,
  suite: 'cli', timeout: 120)
test('packaging', find_program('test-packaging.sh'),
  args: [meson.project_build_root(), meson.project_source_root()],
  depends: [libgsc, libgsc_index, gsc_match], suite: 'cli', timeout: 120)
# The batch jobs over MPI ranks (issue 11): the plain run's bytes under
# mpirun -n 1, 2, 3, and a killed rank; skipped in a build without MPI.
test('mpi', find_program('test-mpi.sh'),
  args: [meson.project_build_root(), meson.project_source_root(),
    mpi_dep.found() ? 'mpi' : 'none'],
  depends: [sqlrun, gsc_index_exe, gsc_gen],
  suite: 'cli', timeout: 600, is_parallel: false)
# gsc-query over the shards of one collection.
test('query-shards', find_program('test-query-shards.sh'),
  args: [meson.project_build_root(), meson.project_source_root()],
  depends: [gsc_index_exe, gsc_query, gsc_gen], suite: 'cli', timeout: 300)
# The reproductions of the adversarial run of issue 7, one block a finding.
test('adversarial', find_program('test-adversarial.sh'),
  args: [meson.project_build_root(), meson.project_source_root()],
  depends: [sqlrun, gsc_index_exe, gsc_query, gsc_gen, gsc_match],
  suite: 'cli', timeout: 600)

# gsc-serve over HTTP on 127.0.0.1 (curl), and its page in headless
# Chromium (selenium; skipped where either is missing).
test('serve', find_program('test-serve.sh'),
  args: [meson.project_build_root(), meson.project_source_root()],
  depends: [gsc_serve, gsc_index_exe, gsc_query, gsc_gen],
  suite: 'cli', timeout: 300)
test('serve-page', find_program('/usr/bin/python3', 'python3'),
  args: [files('test-serve-page.py'), meson.project_build_root()],
  depends: [gsc_serve, gsc_index_exe, gsc_gen],
  suite: 'cli', timeout: 300)

# The store and the search: golden BLOBs, schema checks, the FLANN
# prefilter, concurrency and crash safety.  Linked statically for the
# private BLOB codecs of index-priv.h.
# zlib: the test writes streams of its own, as earlier stores hold them.
exe = executable('test-index', 'test-index.c',
  c_args: test_args,
  dependencies: [gsc_index_static_dep, gen_dep, dependency('zlib')])
test('index', exe, suite: 'unit', timeout: 300)

# The unit suite under ASan and UBSan, and the fuzzers for a bounded time,
# each in a build of its own beside this one (see the scripts).
test('sanitize', find_program('sanitize.sh'),
  args: [meson.project_build_root(), meson.project_source_root()],
  suite: 'sanitize', timeout: 3600, is_parallel: false)
test('fuzz', find_program('fuzz/run.sh'),
  args: [meson.project_build_root(), meson.project_source_root(), '15'],
  suite: 'fuzz', timeout: 1800, is_parallel: false)
