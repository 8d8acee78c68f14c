# The Python module gsc (python/gscmodule.c): libgsc and libgsc-index for
# CPython and numpy, built when an interpreter with numpy and its headers
# is found (option python: auto), and its pytest suite.
if get_option('python').disabled()
  subdir_done()
endif
pymod = import('python')
py_found = false
# The first python3 on PATH may be one without numpy (a pyenv shim, a
# virtualenv); Debian's (python3-numpy, python3-dev) is tried next.
foreach cand : ['python3', '/usr/bin/python3']
  p = pymod.find_installation(cand, modules: ['numpy'], required: false)
  if p.found() and p.dependency(required: false).found()
    py = p
    py_found = true
    break
  endif
endforeach
if not py_found
  if get_option('python').enabled()
    error('python: no python3 with numpy and its headers (Debian: python3-dev python3-numpy)')
  endif
  message('python: no python3 with numpy and its headers: the gsc module is not built')
  subdir_done()
endif

numpy_inc = run_command(py, '-c', 'import numpy; print(numpy.get_include())',
  check: true).stdout().strip()

# Where the module goes: meson's choice, unless that folder is not on the
# interpreter's sys.path while another under the prefix is (Debian's
# interpreter reads /usr/local/lib/python3.X/dist-packages, meson picks
# /usr/local/lib/python3/dist-packages: meson issue 8739).  An explicit
# -Dpython.platlibdir wins.
py_where = {}
if get_option('python.platlibdir') == ''
  py_dir = run_command(py, '-c', '''
import sys
d, prefix = sys.argv[1], sys.argv[2].rstrip("/") + "/"
on_path = [p for p in sys.path
           if p.startswith(prefix) and p.endswith(("site-packages", "dist-packages"))]
print(d if d in sys.path or not on_path else on_path[0])
''', py.get_install_dir(), get_option('prefix'), check: true).stdout().strip()
  py_where = {'install_dir': py_dir}
endif

gsc_py = py.extension_module('gsc', 'gscmodule.c',
  include_directories: include_directories(numpy_inc, is_system: true),
  dependencies: [py.dependency(), gsc_index_dep, gsc_dep],
  # -Wall -Wextra without -Wpedantic: numpy's API is a table of function
  # pointers kept as void *, and so are CPython's type slots.
  override_options: ['warning_level=2'],
  install_rpath: get_option('prefix') / get_option('libdir'),
  install: true, kwargs: py_where)

# pytest over the built module and commands (exit 77, a skip, without
# pytest); the Kimia check reads ../shared/data and skips without it.
test('python', py,
  args: [files('tests/run.py'), meson.current_source_dir() / 'tests'],
  env: {
    'PYTHONPATH': meson.current_build_dir(),
    'GSC_BUILD_ROOT': meson.project_build_root(),
    'GSC_SOURCE_ROOT': meson.project_source_root(),
  },
  depends: [gsc_py, gsc_gen, gsc_index_exe, gsc_query, gsc_match],
  suite: 'python', timeout: 300)
