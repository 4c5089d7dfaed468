bench_frames_exe = executable('mirage-bench-frames', 'bench_frames.c',
  dependencies: [level_dep, render_dep, core_json_dep])
bench_shadows_exe = executable('mirage-bench-shadows', 'bench_shadows.c',
  dependencies: [level_dep, render_dep, shadow_dep, core_json_dep])
bench_vobj_exe = executable('mirage-bench-vobj', 'bench_vobj.c', 'bench_kit.c',
  dependencies: [level_dep, vobj_dep, portal_dep, core_json_dep])
bench_cluster_exe = executable('mirage-bench-cluster', 'bench_cluster.c', 'bench_kit.c',
  dependencies: [level_dep, vobj_dep, portal_dep, net_dep, core_json_dep])
