# One image for every doanet service; the router runs the official eclipse/zenoh image.
# Two stages: the first builds the wheel from the sources, the second installs only that wheel (no source
# tree in the image) and runs as an unprivileged user. Build context: the repository (see .dockerignore).
FROM python:3.11-slim AS build
WORKDIR /src
COPY pyproject.toml README.md ./
COPY doanet ./doanet
COPY common ./common
COPY services ./services
COPY deploy ./deploy
RUN pip wheel --no-cache-dir --no-deps --wheel-dir /dist .

FROM python:3.11-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends libportaudio2 libsndfile1 espeak-ng \
 && rm -rf /var/lib/apt/lists/*
COPY --from=build /dist /dist
# The compose graph simulates room audio (doa-agent source=sim): the 'sim' extra. A robot image needs none.
ARG EXTRAS=sim
RUN pip install --no-cache-dir "$(ls /dist/doanet-*.whl)[${EXTRAS}]" && rm -rf /dist
RUN useradd --create-home --uid 10001 doanet
USER doanet
WORKDIR /home/doanet
ENTRYPOINT ["doanet"]
CMD ["--help"]
