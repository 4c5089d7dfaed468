app_lib = static_library('mirage_app', 'app_cli.c', 'app_render.c', 'app_check.c',
  'app_walk.c', 'app_move.c', 'app_shadow.c', 'app_cluster.c',
  dependencies: [level_dep, render_dep, trace_dep, shadow_dep, sdl2_dep, stb_dep, core_json_dep, net_dep])
mirage_exe = executable('mirage', 'main.c', link_with: app_lib,
  dependencies: [level_dep, render_dep, trace_dep, shadow_dep, sdl2_dep, stb_dep, core_json_dep, net_dep], install: true)
