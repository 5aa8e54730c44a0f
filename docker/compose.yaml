# binpick on one Docker host: a router container and one container per service, all from one image.
# The services connect to the router by its service name; a multi-host deployment joins one router per host
# with docker/zenoh/router-multihost.json5
# (python -m services.router --zenoh-config docker/zenoh/router-multihost.json5). Multicast scouting stays off everywhere.
x-service: &service
  image: binpick:latest
  build: { context: .., dockerfile: docker/Dockerfile }
  restart: unless-stopped
  depends_on: [router]
  environment:
    BINPICK_ROUTER: tcp/router:7447
    BINPICK_ALLOW_REMOTE: "1"
    MUJOCO_GL: egl

services:
  router:
    image: binpick:latest
    build: { context: .., dockerfile: docker/Dockerfile }
    restart: unless-stopped
    command: ["python", "-m", "services.router", "--listen", "tcp/router:7447"]
    environment:
      BINPICK_ALLOW_REMOTE: "1"
  recorder:
    <<: *service
    command: ["python", "-m", "services.recorder"]
    volumes: ["../recordings:/opt/binpick/recordings"]
  sim:
    <<: *service
    command: ["python", "-m", "sim"]
  recognition:
    <<: *service
    command: ["python", "-m", "services.recognition"]
  grasp:
    <<: *service
    command: ["python", "-m", "services.grasp"]
  path:
    <<: *service
    command: ["python", "-m", "services.path"]
  cell:
    <<: *service
    command: ["python", "-m", "services.cell"]
