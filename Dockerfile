# One image for every graspcycle service (docker compose runs each as `python -m services.<name>`).
FROM python:3.11-slim

RUN apt-get update \
    && apt-get install -y --no-install-recommends libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 \
    && rm -rf /var/lib/apt/lists/*

ENV MUJOCO_GL=egl \
    PYTHONUNBUFFERED=1 \
    GC_DATA_DIR=/data

WORKDIR /app
COPY pyproject.toml README.md ./
COPY proto ./proto
COPY grasp ./grasp
COPY services ./services
COPY graspcycle ./graspcycle
COPY bench ./bench
RUN pip install --no-cache-dir .

VOLUME ["/data"]
CMD ["graspcycle", "--help"]
