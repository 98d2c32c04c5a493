# Source at the end of each device call: what the next call (on a fresh machine too) needs to
# resume, in $OUT/resume; copy it to .gpu-carry/resume here and carry that.
mkdir -p $OUT/resume/runs
for r in /tmp/exp/runs/*; do [ -d "$r" ] || continue; n=$(basename $r); mkdir -p $OUT/resume/runs/$n/checkpoints; cp $r/config.json $r/metrics.jsonl $OUT/resume/runs/$n/ 2>/dev/null; cp $r/checkpoints/latest.pt $OUT/resume/runs/$n/checkpoints/ 2>/dev/null; done
cp /tmp/exp/done.json $OUT/resume/ 2>/dev/null; true
