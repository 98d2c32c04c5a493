# Source at the end of each device call: what the next call (on a fresh machine too) needs to
# resume, as one archive $OUT/resume.tar (files come back from at most two folders below $OUT);
# copy it to .gpu-carry/resume.tar here and carry that. gpu_experiment.py writes a smaller one
# (checkpoints without the worlds' state); this full one is for a call in which it did not end.
[ -f $OUT/resume.tar ] || (cd /tmp/exp 2>/dev/null && tar cf $OUT/resume.tar --ignore-failed-read done.json $(ls -d runs/*/config.json runs/*/metrics.jsonl runs/*/checkpoints/latest.pt 2>/dev/null)); true
# The kernels this machine compiled (the sdf thread's CUDA-only ones take minutes to compile),
# packed as benchmarks/cuda_kernel_cache.py packs its own, so that the next session's staging
# carries them too (docs/gpu_sessions.md, "Staging").
[ -d /tmp/wcache/1.19.0 ] && tar cf - -C /tmp/wcache/1.19.0 . | xz -T0 -6 > $OUT/warp_cuda_cache_sm90.tar.xz; true
