# One image for every binpick service; the command picks the service (see compose.yaml).
FROM python:3.11-slim-bookworm
WORKDIR /opt/binpick
COPY pyproject.toml constraints.txt README.md Makefile ./
COPY docker/setup.sh docker/setup.sh
COPY common common
COPY services services
COPY sim sim
COPY docker/zenoh docker/zenoh
RUN bash docker/setup.sh
ENV PATH="/opt/binpick/.venv/bin:${PATH}" \
    MUJOCO_GL=egl \
    PYTHONUNBUFFERED=1
# services connect to the router named in BINPICK_ROUTER and read their identity from BINPICK_SECURITY_DIR
# (compose sets both and mounts each container its own secrets; none is in the image)
CMD ["python", "-m", "services.router"]
