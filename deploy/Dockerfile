# syntax=docker/dockerfile:1.7
#
# GeoNav CPU image: every service and the CPU perception worker, one entry point.
#
#   docker build -f deploy/Dockerfile -t geonav:0.1.0 .          (from the repository root)
#   docker run --rm geonav:0.1.0 serve router                     (geonav serve <service>)
#
# The five HTTP services, the router and `perception-worker` all run from this image; what runs is
# the command (`serve <service>`), how it runs is GEONAV_* environment variables (deploy/README.md).
# There is no HEALTHCHECK here because the probe differs per service (port 8101..8105, the router's
# TCP port, the worker's optional HTTP port): compose and Kubernetes declare it per service.

ARG PYTHON_IMAGE=python:3.11.11-slim-bookworm

# --- build: a virtual environment with torch (CPU) and the project -----------------------------
FROM ${PYTHON_IMAGE} AS build
ENV PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_NO_CACHE_DIR=1 \
    PYTHONDONTWRITEBYTECODE=1
RUN python -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH
RUN pip install pip==24.3.1 setuptools==75.6.0 wheel==0.45.1
# torch first, from the official CPU index: left to pip and PyPI, the `torch==2.13.0` requirement
# of pyproject.toml would pull the multi-GB CUDA build. The project install below then finds it
# satisfied (2.13.0+cpu matches ==2.13.0) and leaves it alone.
RUN pip install --index-url https://download.pytorch.org/whl/cpu torch==2.13.0
WORKDIR /src
COPY pyproject.toml README.md ./
COPY shared ./shared
COPY services ./services
RUN pip install . \
 && python -c "import torch, zenoh, fastapi, cv2, shapely, networkx, transformers; assert torch.version.cuda is None, torch.__version__" \
 && geonav --help > /dev/null

# --- runtime: the virtual environment on the same base, non-root --------------------------------
FROM ${PYTHON_IMAGE} AS runtime
RUN groupadd --system --gid 10001 geonav \
 && useradd --system --uid 10001 --gid geonav --home-dir /var/lib/geonav --shell /usr/sbin/nologin geonav \
 && mkdir -p /var/lib/geonav/data /var/lib/geonav/state /etc/geonav/zenoh \
 && chown -R geonav:geonav /var/lib/geonav
COPY --from=build /opt/venv /opt/venv
COPY deploy/zenoh/router.json5 /etc/geonav/zenoh/router.json5
# No model or dataset is downloaded at run time; matplotlib and caches write under /tmp so the
# root file system can be read-only (Kubernetes: readOnlyRootFilesystem + an emptyDir on /tmp).
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    HF_HUB_OFFLINE=1 \
    TRANSFORMERS_OFFLINE=1 \
    MPLCONFIGDIR=/tmp/matplotlib \
    XDG_CACHE_HOME=/tmp/cache
WORKDIR /var/lib/geonav
USER 10001:10001
# HTTP: simulator 8101, perception 8102, memory 8103, reasoner 8104, orchestrator 8105;
# Zenoh router 7447; a perception worker's optional probes/metrics port 8110.
EXPOSE 7447 8101 8102 8103 8104 8105 8110
ENTRYPOINT ["geonav"]
CMD ["serve", "orchestrator"]
