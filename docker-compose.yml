# The default scene as one container per process: the same graph `make demo` starts.
# Router: the official eclipse/zenoh image (same version as the eclipse-zenoh Python package) reading
# deploy/zenoh/router.json5. Everything else: one image built from this repository, configured by
# environment only (deploy/compose.env plus per-service variables), connecting to the router by name.
#   docker compose up --build        then, in another terminal:  docker compose run --rm watch

x-doanet: &doanet
  build:
    context: .
    dockerfile: deploy/Dockerfile
  image: doanet:latest
  env_file: deploy/compose.env
  depends_on: [router]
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
    restart: unless-stopped

  pose-kinect-sw:
    <<: *doanet
    command: ["pose-agent"]
    environment:
      DOANET_ROBOT_ID: kinect-sw
      DOANET_SOURCE: scene
      DOANET_SCENE: /app/deploy/scenes/default.toml
      DOANET_SERVICE_ID: kinect-sw

  doa-kinect-sw:
    <<: *doanet
    command: ["doa-agent"]
    environment:
      DOANET_SENSOR_ID: kinect-sw
      DOANET_SOURCE: sim
      DOANET_SCENE: /app/deploy/scenes/default.toml
      DOANET_SERVICE_ID: kinect-sw

  pose-kinect-se:
    <<: *doanet
    command: ["pose-agent"]
    environment:
      DOANET_ROBOT_ID: kinect-se
      DOANET_SOURCE: scene
      DOANET_SCENE: /app/deploy/scenes/default.toml
      DOANET_SERVICE_ID: kinect-se

  doa-kinect-se:
    <<: *doanet
    command: ["doa-agent"]
    environment:
      DOANET_SENSOR_ID: kinect-se
      DOANET_SOURCE: sim
      DOANET_SCENE: /app/deploy/scenes/default.toml
      DOANET_SERVICE_ID: kinect-se

  pose-rover:
    <<: *doanet
    command: ["pose-agent"]
    environment:
      DOANET_ROBOT_ID: rover
      DOANET_SOURCE: scene
      DOANET_SCENE: /app/deploy/scenes/default.toml
      DOANET_SERVICE_ID: rover

  doa-rover-kinect:
    <<: *doanet
    command: ["doa-agent"]
    environment:
      DOANET_SENSOR_ID: rover-kinect
      DOANET_SOURCE: sim
      DOANET_SCENE: /app/deploy/scenes/default.toml
      DOANET_SERVICE_ID: rover-kinect

  fusion:
    <<: *doanet
    command: ["fusion"]
    environment:
      DOANET_METHOD: ml

  watch:
    <<: *doanet
    command: ["watch"]
    environment:
      DOANET_SCENE: /app/deploy/scenes/default.toml
    restart: "no"
    profiles: ["client"]
