# The whole graspcycle stack, one service per container (DESIGN §2).
# `docker compose up` then: library on http://localhost:8000, Rerun web viewer on http://localhost:9090.

x-service: &service
  image: graspcycle:latest
  build: .
  restart: unless-stopped
  depends_on: [router]
  environment: &service-env
    GC_ROUTER: tcp/router:7447
    GC_ROBOT: armar3b
    GC_DATA_DIR: /data
    GC_RECORDING_ID: graspcycle-compose
    GC_RERUN: rerun+http://rerun:9876/proxy
    MUJOCO_GL: egl

services:
  router:
    # The official zenoh router; deploy/zenoh/router.json5 listens on 7447 with multicast
    # scouting off (it fails in Docker; DESIGN §3). Clients connect to tcp/router:7447.
    image: eclipse/zenoh:1.10.2
    command: ["-c", "/etc/zenoh/router.json5"]
    volumes:
      - ./deploy/zenoh/router.json5:/etc/zenoh/router.json5:ro
    ports:
      - "7447:7447"
    restart: unless-stopped

  rerun:
    image: graspcycle:latest
    build: .
    command: ["rerun", "--serve-web", "--bind", "0.0.0.0", "--port", "9876", "--web-viewer-port", "9090"]
    ports:
      - "9090:9090"
      - "9876:9876"
    restart: unless-stopped

  robot_sim:
    <<: *service
    command: ["python", "-m", "services.robot_sim"]

  perception:
    <<: *service
    command: ["python", "-m", "services.perception"]

  learner:
    <<: *service
    command: ["python", "-m", "services.learner"]
    volumes:
      - learner-data:/data

  library:
    <<: *service
    command: ["python", "-m", "services.library"]
    environment:
      <<: *service-env
      GC_LIBRARY_HOST: 0.0.0.0
      GC_LIBRARY_PORT: "8000"
    ports:
      - "8000:8000"
    volumes:
      - library-data:/data

  executor:
    <<: *service
    command: ["python", "-m", "services.executor"]

volumes:
  library-data:
  learner-data:
