#!/bin/sh
# run.sh SCHEDULE ACTORS: one 300-episode quick-switch run, its JSON summary appended to out-SCHEDULE-ACTORS.jsonl
d=${BENCH:-bench}/run-$1-$2
rm -rf $d
exec ${GARLA:-garla} train --config ${BENCH:-bench}/$1.toml --actors $2 --run-dir $d --json >> ${BENCH:-bench}/out-$1-$2.jsonl 2>/dev/null
