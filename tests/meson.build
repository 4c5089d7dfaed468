# Mirage's tests. Suites: unit (pure CPU), embree, gpu (lavapipe, validation
# on), window (Xvfb), cli, net (the worker daemon, the cluster client, the
# systemd unit), accuracy (against the Embree reference); the
# README's Tests section names the same ones (the readme-suites test).
# `meson test --setup sanitize` in an -Db_sanitize=address,undefined build
# runs them all under ASan/UBSan.
lvp_icd = '/usr/share/vulkan/icd.d/lvp_icd.x86_64.json'
test_env = environment({
  'MIRAGE_VALIDATION': '1',
  'VK_ICD_FILENAMES': lvp_icd,
  'MIRAGE_BIN': mirage_exe.full_path(),
  'MIRAGE_WORKER_BIN': mirage_worker_exe.full_path(),
  'MIRAGE_SOURCE': meson.project_source_root(),
})
# In a sanitizer tree (ASan/UBSan, TSan) the long suites -- accuracy,
# shadows, stability, window, cli, readme, net -- run a subset that still
# reaches every code path (MIRAGE_QUICK=1: each test says which); the plain
# tree runs them whole. Time bounds scale by mirage_tap.slowdown() instead.
if get_option('b_sanitize') != 'none'
  test_env.set('MIRAGE_QUICK', '1')
endif
# ThreadSanitizer's own subset (the net test: the one configuration of the
# most threads, 4 workers and a local thread): a sanitized worker loads a
# level ten times slower, and races need threads, not cameras.
if get_option('b_sanitize').contains('thread')
  test_env.set('MIRAGE_TSAN', '1')
endif

unit_tests = {
  'core': [files('test_core.c'), [core_dep]],
  'math': [files('test_math.c'), [core_dep]],
  'portal': [files('test_portal.c'), [portal_dep]],
  'scene': [files('test_scene.c'), [scene_dep]],
  'level': [files('test_level.c'), [level_dep]],
}
foreach name, t : unit_tests
  exe = executable('test_' + name, t[0], dependencies: t[1])
  test(name, exe, protocol: 'tap', suite: 'unit', env: test_env, timeout: 120)
endforeach

test_ray = executable('test_ray', 'test_ray.c', '../engine/app/app_move.c',
  include_directories: include_directories('../engine/app'),
  dependencies: [ray_dep])
test('ray', test_ray, protocol: 'tap', suite: 'embree', env: test_env, timeout: 120)
test_trace = executable('test_trace', 'test_trace.c', dependencies: [trace_dep])
test('trace', test_trace, protocol: 'tap', suite: 'embree', env: test_env, timeout: 120)
test_vobj = executable('test_vobj', 'test_vobj.c', dependencies: [vobj_dep, level_dep])
test('vobj', test_vobj, protocol: 'tap', suite: 'embree', env: test_env, timeout: 120)
# The worker system's tile protocol against a cluster client on a thread of
# its own (claims, blobs, give-backs, repeats, spot checks, remote_only), CPU
# only: what the TSan tree (build-tsan/) runs it for.
test_vob_system = executable('test_vob_system', 'test_vob_system.c', dependencies: [vobj_dep, level_dep])
test('vob_system', test_vob_system, protocol: 'tap', suite: 'embree', env: test_env, timeout: 120)
test_optics = executable('test_optics', 'test_optics.c', dependencies: [vobj_dep, level_dep])
test('optics', test_optics, protocol: 'tap', suite: 'embree', env: test_env, timeout: 120)
test_shadow = executable('test_shadow', 'test_shadow.c', dependencies: [shadow_dep])
test('shadow', test_shadow, protocol: 'tap', suite: 'embree', env: test_env, timeout: 120)

sh = find_program('sh')

# SPIR-V of every shader passes spirv-val. Without spirv-val one test stands
# in for them: a skip locally, a failure in CI (CI=true).
spirv_val = find_program('spirv-val', required: false)
if spirv_val.found()
  foreach spv : shader_spv
    test('spirv-val ' + spv.full_path().split('/')[-1], spirv_val,
      args: ['--target-env', 'vulkan1.3', spv], suite: 'unit')
  endforeach
else
  test('spirv-val', sh, args: [files('missing_tool.sh'), 'spirv-val', 'spirv-tools'], protocol: 'tap',
    suite: 'unit', env: test_env)
endif

gpu_tests = {
  'frames': files('test_frames.c'),
  'leaks': files('test_leaks.c'),
  'stability': files('test_stability.c'),
  'regen': files('test_regen.c'),
  'analytic': files('test_analytic.c'),
}
foreach name, src : gpu_tests
  exe = executable('test_' + name, src, dependencies: [render_dep, level_dep, ray_dep, trace_dep, stb_dep, cglm_dep])
  test(name, exe, protocol: 'tap', suite: 'gpu', env: test_env, timeout: 600)
endforeach

# The swapchain asked for a window with no area: the gpu module's own test,
# on a real X window (lavapipe has no VK_EXT_headless_surface), under Xvfb.
xcb_dep = dependency('xcb', required: false)
xvfb_run = find_program('xvfb-run', required: false)
if xcb_dep.found()
  test_gpu_swapchain = executable('test_gpu_swapchain', 'test_gpu_swapchain.c',
    dependencies: [gpu_dep, render_dep, level_dep, xcb_dep])
  if xvfb_run.found()
    test('gpu_swapchain', xvfb_run, args: ['-a', test_gpu_swapchain], protocol: 'tap', suite: 'gpu',
      env: test_env, timeout: 120)
  else
    test('gpu_swapchain', test_gpu_swapchain, protocol: 'tap', suite: 'gpu', env: test_env, timeout: 120)
  endif
endif

python3 = find_program('python3')
test('window', python3, args: [files('test_window.py')], protocol: 'tap', suite: 'window',
  env: test_env, timeout: 900, is_parallel: false)

# The command line's contract (DESIGN.md section 1): exit statuses, messages,
# PNG/--stats output, frames, movers, walk without a display.
test('cli', python3, args: [files('test_cli.py')], protocol: 'tap', suite: 'cli', env: test_env, timeout: 300)

# The README's commands as written: its bin/mirage render, check and walk examples run
# (outputs into a temporary directory, at 64x36), its synopses' and benchmarks' options
# are in their --help, its ./dev.sh verbs are dev.sh's.
test('readme', python3, args: [files('test_readme.py'), meson.project_build_root()], protocol: 'tap',
  suite: 'cli', env: test_env, timeout: 300)

# LeakSanitizer still reports a leak of Mirage's on a path through the
# validation layer (MIRAGE_TEST_PLANT_LEAK, in sanitizer builds only), and
# tests/lsan.supp does not hide it. Only an AddressSanitizer build has the test.
if get_option('b_sanitize').contains('address')
  test('lsan', python3, args: [files('test_lsan.py')], protocol: 'tap', suite: 'gpu',
    env: test_env, timeout: 300)
endif

# meson test --setup sanitize (in a -Db_sanitize=address,undefined build).
add_test_setup('sanitize',
  env: {
    'LSAN_OPTIONS': 'suppressions=' + meson.current_source_dir() / 'lsan.supp' + ':print_suppressions=0',
    'UBSAN_OPTIONS': 'print_stacktrace=1:halt_on_error=1',
    'ASAN_OPTIONS': 'detect_leaks=1:abort_on_error=1',
  },
  timeout_multiplier: 4)

# meson test --setup tsan (in a -Db_sanitize=thread build; ./dev.sh test's
# build-tsan/ runs the net suite, the core unit test and vob_system in it).
# The first report fails the test. tests/tsan.supp ignores what lavapipe and
# the validation layer (uninstrumented, synchronising by futexes the
# sanitizer cannot see) do inside themselves, nothing of Mirage's.
add_test_setup('tsan',
  env: { 'TSAN_OPTIONS': 'halt_on_error=1:second_deadlock_stack=1:suppressions='
                         + meson.current_source_dir() / 'tsan.supp' + ':print_suppressions=0' },
  timeout_multiplier: 4)

test('readme-suites', python3, args: [files('check_suites.py'), meson.project_build_root()], protocol: 'tap',
  suite: 'unit', env: test_env)
test('layers', sh, args: [files('check_layers.sh')], protocol: 'tap', suite: 'unit', env: test_env)
test('headers', sh, args: [files('headers.sh')], protocol: 'tap', suite: 'unit', env: test_env)

# The worker daemon's systemd unit (tools/mirage-worker.service): systemd-analyze
# verify and security --offline=yes, ExecStart pointed at the built daemon once
# net/worker defines mirage_worker_exe (/bin/true in its place until then).
unit_args = [files('check_unit.sh')]
if is_variable('mirage_worker_exe')
  unit_args += mirage_worker_exe
endif
# The cluster on loopback: 1, 2 and 4 workers against local rendering (the
# full camera matrix here, one camera per case under the sanitizers).
net_env = test_env
net_env.set('MIRAGE_BENCH_CLUSTER_BIN', bench_cluster_exe.full_path())
test('net', python3, args: [files('test_net.py')], protocol: 'tap', suite: 'net', env: net_env, timeout: 600,
  depends: [mirage_worker_exe, mirage_exe, bench_cluster_exe], priority: 8)
# The client under faults: killed, stopped, garbage, mute, late and all-gone
# workers, and behind a proxy of the test's one cut off and one reset
# mid-result, every frame identical to local rendering; fake workers without
# the key (BUSY, ERROR AUTH, a malformed HELLO, a keyless proof, a length too
# long for a handshake) retried with back-off, another kernel given up.
test('net_faults', python3, args: [files('test_net_faults.py')], protocol: 'tap', suite: 'net', env: net_env,
  timeout: 300, depends: [mirage_worker_exe, mirage_exe])
# The walkthrough with workers: a scripted funhouse walk in which no frame
# waits while workers join, die, hang and come back, and the F1 overlay's
# worker lines, on a display of Xvfb's (without xvfb-run: a skip, in CI a
# failure).
net_walk_args = [files('test_net_walk.py')]
net_walk_cmd = python3
if xvfb_run.found()
  net_walk_args = ['-a', '-s', '-screen 0 1400x900x24', python3.full_path()] + net_walk_args
  net_walk_cmd = xvfb_run
endif
test('net_walk', net_walk_cmd, args: net_walk_args, protocol: 'tap', suite: 'net', env: net_env, timeout: 300,
  is_parallel: false, depends: [mirage_worker_exe, mirage_exe])
test('systemd-unit', sh, args: unit_args, protocol: 'tap', suite: 'net', env: test_env)

# The worker daemon against hostile peers (a wrong key, another version,
# truncated, oversized and random frames, a frame too long for a handshake,
# a silent peer, a connect storm and idle sockets against the handshake pool,
# BUSY at --max-conns engines, an engine that reads nothing (paused, then
# closed past the queue's cap, memory bounded), a silent authenticated
# engine, a replayed handshake, a reflected proof, another kernel, forged and
# malformed frames, an engine gone mid-level, a level larger than the cache,
# a cache folder not the worker's own and links planted in it, a key of
# another user), each followed by a healthy engine served in full.
net_worker_env = test_env
net_worker_env.set('MIRAGE_WORKER_BIN', mirage_worker_exe.full_path())
test_net_worker = executable('test_net_worker', 'test_net_worker.c', dependencies: [net_dep, level_dep])
test('net_worker', test_net_worker, protocol: 'tap', suite: 'net', env: net_worker_env,
  depends: mirage_worker_exe, timeout: 120)

# Level packs (net/net_pack.c): only the level's own files, only regular ones.
test_net_pack = executable('test_net_pack', 'test_net_pack.c', dependencies: [net_dep, level_dep])
test('net_pack', test_net_pack, protocol: 'tap', suite: 'net', env: test_env, timeout: 60)

# The client's bookkeeping (net/net_sched.c) on a simulated clock: silence,
# deadlines, duplicates, bad results, back-off of each kind, spot-check sampling.
test_net_sched = executable('test_net_sched', 'test_net_sched.c', dependencies: [net_proto_dep])
test('net_sched', test_net_sched, protocol: 'tap', suite: 'net', env: test_env, timeout: 60)
# The load balancing's arithmetic (net/net_balance.c): the paper's formulas
# (1) and (2) with their fixes, credit windows, the straggler threshold.
test_net_balance = executable('test_net_balance', 'test_net_balance.c', dependencies: [net_proto_dep])
test('net_balance', test_net_balance, protocol: 'tap', suite: 'net', env: test_env, timeout: 60)

# Accuracy against the Embree reference (mean FLIP; flip-evaluator in .venv).
# The accuracy suite's tests run beside others (they measure pixels, not
# time), the longest first (priority): a frame test beside them only
# shares the cores, and the two that time frames or faults (window,
# net_walk) still run alone.
test('accuracy', python3, args: [files('test_accuracy.py')], protocol: 'tap', suite: 'accuracy',
  env: test_env, timeout: 1800, priority: 10)

# A minified checkerboard in a convex mirror (tests/data/levels/minified,
# tools/gen_minified.py): curved-window FLIP at --aa 4 and 1, and the same paths as its plain twin.
test('minified', python3, args: [files('test_minified.py')], protocol: 'tap', suite: 'accuracy',
  env: test_env, timeout: 300)

test('shadows', python3, args: [files('test_shadows.py')], protocol: 'tap', suite: 'accuracy',
  env: test_env, timeout: 1800, priority: 9)

# libFuzzer targets of the frame decoder, the tile-result validator and the
# level loader, in a tree of their own (-Dfuzz=true with clang; dev.sh's
# build-fuzz/, which ./dev.sh test replays and fuzzes: tests/fuzz/README.md).
if get_option('fuzz')
  subdir('fuzz')
endif
