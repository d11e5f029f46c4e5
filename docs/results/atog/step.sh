# Sourced by the results scripts under docs/results/atog/ (after they set `garla` and `here`):
# `step NAME ARGS...` runs `$garla ARGS...` once, its JSON output to $here/NAME.json and
# /usr/bin/time -v's report (peak resident memory) to $here/NAME.time; a step whose JSON
# exists is skipped, so an interrupted script resumes.
step() {
  local name=$1
  shift
  [ -s "$here/$name.json" ] && return 0
  /usr/bin/time -v -o "$here/$name.time" "$garla" "$@" > "$here/$name.json.part"
  mv "$here/$name.json.part" "$here/$name.json"
}
