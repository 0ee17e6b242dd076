# Sourced by the device scripts: the Warp kernel cache carried between machines (the first MyoLeg env compiles for
# ~4 minutes; with the cache it is built in seconds). Carry it as artifacts/gpu/warp_cache.tgz.
restore_warp_cache() {  # $1: the carried tarball
  if [ -f "$1" ] && [ ! -d ~/.cache/warp ]; then
    mkdir -p ~/.cache && tar xzf "$1" -C ~/.cache && echo "warp kernel cache restored"
  fi
}
save_warp_cache() {  # $1: $OUT; only with SAVE_WARP_CACHE=1, and only if it fits one returned file
  if [ "${SAVE_WARP_CACHE:-0}" = 1 ] && [ -d ~/.cache/warp ]; then
    tar czf "$1/warp_cache.tgz" -C ~/.cache warp && du -h "$1/warp_cache.tgz"
    [ "$(stat -c %s "$1/warp_cache.tgz")" -lt 16000000 ] || { echo "warp cache too large to return"; rm "$1/warp_cache.tgz"; }
  fi
}
