# Modules in dependency order; each is a static library plus a dependency
# object, so every meson.build names exactly what it stands on.
subdir('core')
subdir('scene')
subdir('level')
subdir('ray')
subdir('trace')
subdir('shadow')
subdir('vobj')
subdir('gpu')
subdir('render')
# app comes after net/ (the top-level meson.build): it links the cluster client.
