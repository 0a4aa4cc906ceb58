# The default scene as one container per process: the same graph `make demo` starts.
# Router: the official eclipse/zenoh image (same version as the eclipse-zenoh Python package) reading
# deploy/zenoh/router.json5. Everything else: one image built from this repository (the wheel, installed
# for an unprivileged user), configured by environment only (deploy/compose.env plus per-service
# variables), connecting to the router by name. Scene paths are the packaged files (deploy/scenes/...).
# Every doanet service waits for a healthy router and is healthy while its own liveliness token is
# on the router (`doanet status --expect ROLE/ID`).
#   docker compose up --build        then, in another terminal:  docker compose run --rm watch

x-health: &health
  interval: 10s
  timeout: 8s
  retries: 3
  start_period: 30s

x-doanet: &doanet
  build:
    context: .
    dockerfile: deploy/Dockerfile
  image: doanet:latest
  env_file: deploy/compose.env
  depends_on:
    router:
      condition: service_healthy
  init: true
  restart: unless-stopped

services:
  router:
    image: eclipse/zenoh:1.10.2
    init: true
    # The file listens on loopback only; inside the compose network the router must listen on every
    # interface of its container. The host sees it on its own loopback only.
    command: ["--config", "/etc/zenoh/router.json5", "--listen", "tcp/0.0.0.0:7447"]
    volumes:
      - ./deploy/zenoh/router.json5:/etc/zenoh/router.json5:ro
    ports:
      - "127.0.0.1:7447:7447"
    healthcheck:
      <<: *health
      # The image is Alpine (busybox nc): healthy once the router accepts TCP on its listening port.
      test: ["CMD-SHELL", "nc -z 127.0.0.1 7447 || exit 1"]
    restart: unless-stopped

  pose-kinect-sw:
    <<: *doanet
    command: ["pose-agent"]
    environment:
      DOANET_ROBOT_ID: kinect-sw
      DOANET_SOURCE: scene
      DOANET_SCENE: deploy/scenes/default.toml
      DOANET_SERVICE_ID: kinect-sw
    healthcheck:
      <<: *health
      test: ["CMD", "doanet", "status", "--timeout-s", "2", "--expect", "pose-agent/kinect-sw"]

  doa-kinect-sw:
    <<: *doanet
    command: ["doa-agent"]
    environment:
      DOANET_SENSOR_ID: kinect-sw
      DOANET_SOURCE: sim
      DOANET_SCENE: deploy/scenes/default.toml
      DOANET_SERVICE_ID: kinect-sw
    healthcheck:
      <<: *health
      test: ["CMD", "doanet", "status", "--timeout-s", "2", "--expect", "doa-agent/kinect-sw"]

  pose-kinect-se:
    <<: *doanet
    command: ["pose-agent"]
    environment:
      DOANET_ROBOT_ID: kinect-se
      DOANET_SOURCE: scene
      DOANET_SCENE: deploy/scenes/default.toml
      DOANET_SERVICE_ID: kinect-se
    healthcheck:
      <<: *health
      test: ["CMD", "doanet", "status", "--timeout-s", "2", "--expect", "pose-agent/kinect-se"]

  doa-kinect-se:
    <<: *doanet
    command: ["doa-agent"]
    environment:
      DOANET_SENSOR_ID: kinect-se
      DOANET_SOURCE: sim
      DOANET_SCENE: deploy/scenes/default.toml
      DOANET_SERVICE_ID: kinect-se
    healthcheck:
      <<: *health
      test: ["CMD", "doanet", "status", "--timeout-s", "2", "--expect", "doa-agent/kinect-se"]

  pose-rover:
    <<: *doanet
    command: ["pose-agent"]
    environment:
      DOANET_ROBOT_ID: rover
      DOANET_SOURCE: scene
      DOANET_SCENE: deploy/scenes/default.toml
      DOANET_SERVICE_ID: rover
    healthcheck:
      <<: *health
      test: ["CMD", "doanet", "status", "--timeout-s", "2", "--expect", "pose-agent/rover"]

  doa-rover-kinect:
    <<: *doanet
    command: ["doa-agent"]
    environment:
      DOANET_SENSOR_ID: rover-kinect
      DOANET_SOURCE: sim
      DOANET_SCENE: deploy/scenes/default.toml
      DOANET_SERVICE_ID: rover-kinect
    healthcheck:
      <<: *health
      test: ["CMD", "doanet", "status", "--timeout-s", "2", "--expect", "doa-agent/rover-kinect"]

  fusion:
    <<: *doanet
    command: ["fusion"]
    environment:
      DOANET_METHOD: ml
      DOANET_SERVICE_ID: fusion
    healthcheck:
      <<: *health
      test: ["CMD", "doanet", "status", "--timeout-s", "2", "--expect", "fusion/fusion"]

  watch:
    <<: *doanet
    command: ["watch"]
    environment:
      DOANET_SCENE: deploy/scenes/default.toml
    restart: "no"
    profiles: ["client"]
