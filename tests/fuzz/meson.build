# libFuzzer targets (tests/fuzz/README.md). Only in a -Dfuzz=true tree, where
# the libraries carry -fsanitize=fuzzer-no-link (the top meson.build) and
# b_sanitize ASan/UBSan; these link libFuzzer's main.
fuzz_args = ['-fsanitize=fuzzer']
fuzz_scene_lib = static_library('mirage_fuzz_scene', 'fuzz_scene.c', dependencies: [vobj_dep, level_dep])
# The level target's input format (fuzz_parts.h), for it and its seeds.
fuzz_parts_lib = static_library('mirage_fuzz_parts', 'fuzz_parts.c')
fuzz_frame_exe = executable('fuzz_frame', 'fuzz_frame.c', c_args: fuzz_args, link_args: fuzz_args,
  dependencies: [net_proto_dep, core_dep])
fuzz_tile_exe = executable('fuzz_tile', 'fuzz_tile.c', c_args: fuzz_args, link_args: fuzz_args,
  link_with: fuzz_scene_lib, dependencies: [vobj_dep, level_dep])
fuzz_level_exe = executable('fuzz_level', 'fuzz_level.c', c_args: fuzz_args, link_args: fuzz_args,
  link_with: fuzz_parts_lib, dependencies: [level_dep])
# The seed corpus's generator and check (not a fuzz target: its own main).
make_seeds_exe = executable('make_seeds', 'make_seeds.c', link_with: [fuzz_scene_lib, fuzz_parts_lib],
  dependencies: [net_proto_dep, vobj_dep, level_dep, ray_dep])
