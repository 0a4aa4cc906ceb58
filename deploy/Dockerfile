# One image for every doanet service; the router runs the official eclipse/zenoh image.
FROM python:3.11-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends libportaudio2 libsndfile1 espeak-ng \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml README.md ./
COPY doanet ./doanet
COPY common ./common
COPY services ./services
COPY deploy ./deploy
RUN pip install --no-cache-dir .
ENTRYPOINT ["doanet"]
CMD ["--help"]
