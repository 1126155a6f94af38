# One image for every part of uav-oran; the command picks the part:
#   docker run IMAGE serve sdl|rapp|xapp|uav|router      (settings: UAVORAN_* variables)
# docker-compose.yml runs them all with a Zenoh router and PostgreSQL.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

# The CPU build of PyTorch first (from PyPI, plain `torch` would be a CUDA build of several GB).
RUN pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu

COPY pyproject.toml README.md /tmp/uavoran/
COPY uavoran /tmp/uavoran/uavoran
COPY services /tmp/uavoran/services
RUN pip install /tmp/uavoran && rm -rf /tmp/uavoran

RUN useradd --create-home --uid 10001 --user-group uavoran
USER uavoran
WORKDIR /home/uavoran
ENV UAVORAN_DATA_DIR=/home/uavoran/data \
    UAVORAN_CACHE_DIR=/home/uavoran/cache
RUN mkdir -p "$UAVORAN_DATA_DIR" "$UAVORAN_CACHE_DIR"

EXPOSE 8000 8001 8002
# Healthy when the part that process 1 serves is (REST /health, the UAV's liveliness token,
# or the router's listener): python -m services.healthcheck [sdl|rapp|xapp|uav|router]
HEALTHCHECK --interval=15s --timeout=10s --start-period=60s --retries=3 \
    CMD ["python", "-m", "services.healthcheck"]
ENTRYPOINT ["uavoran"]
CMD ["serve", "rapp"]
