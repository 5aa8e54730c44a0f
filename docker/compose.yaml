# binpick on one Docker host: a router container and one container per service, all from one image, talking
# TLS to the router by its service name and authenticating with their own identity (docs/SECURITY.md).
# First, on the host: `binpick credentials deploy --host router` writes ../.binpick/deploy/<identity>/ (each
# with only its own password, the CA certificate, and for the router its certificate and key); each container
# mounts its own directory read-only. Nothing else carries a secret: not the image, not this file.
# A multi-host deployment runs one router per host joined over TLS: docker/zenoh/router-host-a.json5 and
# router-host-b.json5 (python -m services.router --zenoh-config FILE). Multicast scouting stays off everywhere.
x-service: &service
  image: binpick:latest
  build: { context: .., dockerfile: docker/Dockerfile }
  restart: unless-stopped
  depends_on: [router]
  environment: &service-env
    BINPICK_ROUTER: tls/router:7447
    BINPICK_ALLOW_REMOTE: "1"
    BINPICK_SECURITY_DIR: /run/binpick/security
    BINPICK_AWAIT_RECORDER_S: "30"
    MUJOCO_GL: egl

services:
  router:
    image: binpick:latest
    build: { context: .., dockerfile: docker/Dockerfile }
    restart: unless-stopped
    command: ["python", "-m", "services.router", "--listen", "tls/router:7447"]
    environment:
      BINPICK_ALLOW_REMOTE: "1"
      BINPICK_SECURITY_DIR: /run/binpick/security
    volumes: ["../.binpick/deploy/router:/run/binpick/security:ro"]
  recorder:
    <<: *service
    command: ["python", "-m", "services.recorder"]
    environment: { <<: *service-env, BINPICK_IDENTITY: recorder, BINPICK_AWAIT_RECORDER_S: "0" }
    volumes: ["../recordings:/opt/binpick/recordings", "../.binpick/deploy/recorder:/run/binpick/security:ro"]
  sim:
    <<: *service
    command: ["python", "-m", "sim"]
    environment: { <<: *service-env, BINPICK_IDENTITY: sim }
    volumes: ["../.binpick/deploy/sim:/run/binpick/security:ro"]
  recognition:
    <<: *service
    command: ["python", "-m", "services.recognition"]
    environment: { <<: *service-env, BINPICK_IDENTITY: recognition }
    volumes: ["../.binpick/deploy/recognition:/run/binpick/security:ro"]
  grasp:
    <<: *service
    command: ["python", "-m", "services.grasp"]
    environment: { <<: *service-env, BINPICK_IDENTITY: grasp }
    volumes: ["../.binpick/deploy/grasp:/run/binpick/security:ro"]
  path:
    <<: *service
    command: ["python", "-m", "services.path"]
    environment: { <<: *service-env, BINPICK_IDENTITY: path }
    volumes: ["../.binpick/deploy/path:/run/binpick/security:ro"]
  cell:
    <<: *service
    command: ["python", "-m", "services.cell"]
    environment: { <<: *service-env, BINPICK_IDENTITY: cell }
    volumes: ["../.binpick/deploy/cell:/run/binpick/security:ro"]
