# affnas: one image for the API (`affnas serve`), the migrations (`affnas db upgrade`)
# and the CPU training workers (`affnas worker`). See docs/deploy.md.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /app

# The pinned dependencies first, read from pyproject.toml, in their own layer so that a
# change to the code does not reinstall torch. The PyTorch CPU index provides the
# `torch==2.13.0` CPU build (`2.13.0+cpu`), without the CUDA libraries.
COPY pyproject.toml ./
RUN python -c "import tomllib; print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies']))" \
        > /tmp/requirements.txt \
 && pip install --extra-index-url https://download.pytorch.org/whl/cpu -r /tmp/requirements.txt \
 && rm /tmp/requirements.txt
# The optional `tflite` extra (TensorFlow, Keras, LiteRT, the TFLM interpreter), pinned in
# pyproject.toml, in a layer of its own: the workers export and measure TFLite models with it.
RUN python -c "import tomllib; print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['optional-dependencies']['tflite']))" \
        > /tmp/requirements-tflite.txt \
 && pip install --extra-index-url https://download.pytorch.org/whl/cpu -r /tmp/requirements-tflite.txt \
 && rm /tmp/requirements-tflite.txt

# Then the project itself.
COPY . .
RUN pip install --no-deps . \
 && useradd --create-home --uid 1000 --user-group affnas \
 && mkdir -p /data \
 && chown affnas:affnas /data

# Datasets (/data/datasets/<name>/dataset.json), preprocessing caches and artifacts.
# A fresh named volume mounted here starts out owned by the affnas user.
ENV AFFNAS_DATA_DIR=/data
VOLUME /data

USER affnas
ENTRYPOINT ["affnas"]
CMD ["--help"]
