# The fuzz harnesses (libFuzzer), and the same harnesses replaying their
# corpora as ordinary tests.  With -Dfuzz=true (clang) each harness is a
# fuzzer; tests/fuzz/run.sh makes such a build and runs them.
harnesses = {
  'image': [gsc_static_dep],
  'text': [gsc_static_dep],
  'blob': [gsc_index_static_dep],
  'options': [cli_dep],
}
fuzz_corpus = meson.current_source_dir() / 'corpus'
foreach h, deps : harnesses
  if get_option('fuzz')
    executable('fuzz-' + h, 'fuzz-' + h + '.c', dependencies: deps,
      link_args: ['-fsanitize=fuzzer'])
  endif
  exe = executable('replay-' + h, 'fuzz-' + h + '.c', 'replay.c',
    dependencies: deps)
  test('replay-' + h, exe, args: [fuzz_corpus / h], suite: 'unit')
endforeach
