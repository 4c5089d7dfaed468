bench_frames_exe = executable('mirage-bench-frames', 'bench_frames.c',
  dependencies: [level_dep, render_dep])
