test_args = ['-DGSC_SOURCE_ROOT="' + meson.project_source_root() + '"']

unit_tests = [
  'contour',
  'image',
  'curvature',
  'desc',
  'match',
  'shapegen',
]
foreach t : unit_tests
  exe = executable('test-' + t, 'test-' + t + '.c',
    c_args: test_args,
    dependencies: [gsc_static_dep])
  test(t, exe, suite: 'unit', timeout: 120)
endforeach

test('cli', find_program('test-cli.sh'),
  args: [meson.project_build_root(), meson.project_source_root()],
  suite: 'cli', timeout: 300)
