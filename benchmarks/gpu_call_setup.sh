# Source at the start of each device call, after the staged wheels are installed: links the
# packages, points Warp at the carried kernel cache, restores a carried run (.gpu-carry/resume.tar)
# onto a fresh machine and names the card in $OUT/gpu.txt.
ln -sfn $PWD/kernels warp_nutbolt/kernels; ln -sfn $PWD/assets warp_nutbolt/assets; ln -sfn $PWD/viewer warp_nutbolt/viewer
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 WARP_CACHE_PATH=/tmp/wcache
if [ ! -d /tmp/wcache/1.19.0 ] && [ -f .gpu-carry/warp_cuda_cache_sm90.tar.xz ]; then mkdir -p /tmp/wcache/1.19.0 && tar xJf .gpu-carry/warp_cuda_cache_sm90.tar.xz -C /tmp/wcache/1.19.0; fi
# Else the last committed run (RESUME_FROM, a directory laid out as /tmp/exp; set it empty to start afresh).
RESUME_FROM=${RESUME_FROM-docs/results/gpu-h100-2026-12-21-table1}
if [ ! -d /tmp/exp ] && [ -f .gpu-carry/resume.tar ]; then mkdir -p /tmp/exp && tar xf .gpu-carry/resume.tar -C /tmp/exp
elif [ ! -d /tmp/exp ] && [ -n "$RESUME_FROM" ] && [ -d "$RESUME_FROM" ]; then mkdir -p /tmp/exp && cp -r "$RESUME_FROM"/. /tmp/exp/; fi
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader > $OUT/gpu.txt 2>&1; date -u >> $OUT/gpu.txt
