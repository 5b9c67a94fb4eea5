site_name: lfbd
site_description: Learning a diverse repertoire of policies from a few state-only demonstrations
docs_dir: docs
site_dir: site
strict: true
# Pages as page.html, not page/index.html: the built site also reads from file://.
use_directory_urls: false
exclude_docs: |
  examples/**
  hooks/**
  tutorials/**/*.py
  tutorials/**/*.yaml
  tutorials/**/*.npz
  reproduce/**/*.md
  reproduce/**/*.json

theme:
  name: material
  # System fonts: the site loads nothing from outside itself.
  font: false
  features:
    - content.code.copy
    - navigation.sections
    - navigation.top
    - search.suggest

nav:
  - Home: index.md
  - Concepts: concepts.md
  - Quickstart: quickstart.md
  - Configs and sweeps: configs.md
  - Runs and run folders: runs.md
  - Command line: cli.md
  - Archive views and the report: views.md
  - Tutorials:
      - Your own encoder plugin: tutorials/own-encoder.md
      - A gymnasium environment: tutorials/gymnasium.md
      - A MuJoCo arm, two ways: tutorials/reacher.md
      - Your own demonstrations: tutorials/own-demos.md
      - In a notebook: tutorials/notebook.md
      - Behaviour cloning per mode: tutorials/behaviour-cloning.md
      - Reproducing the paper: tutorials/reproducing.md
      - Scaling out: tutorials/scaling.md
      - Sweeps on a cluster: tutorials/cluster-sweeps.md
  - The VAE and the baselines: vae.md
  - The Franka arm: franka.md
  - The highway experiment: highway.md
  - Writing plugins:
      - Packaging and checks: writing-plugins.md
      - Plugin contracts: contracts.md
  - Security and sharing: security.md
  - Architecture: architecture.md
  - API reference:
      - lfbd: reference/lfbd.md
      - lfbd.config: reference/config.md
      - lfbd.registry and preflight: reference/registry.md
      - lfbd.envs: reference/envs.md
      - lfbd.encoders: reference/encoders.md
      - lfbd.archives: reference/archives.md
      - lfbd.emitters: reference/emitters.md
      - lfbd.evaluators: reference/evaluators.md
      - lfbd.callbacks: reference/callbacks.md
      - lfbd.store and the post-run steps: reference/store.md
      - lfbd.views: reference/views.md
      - lfbd.sweeps: reference/sweeps.md
      - lfbd.paper: reference/paper.md
      - lfbd.testing: reference/testing.md
      - lfbd.utils: reference/utils.md
      - lfbd.errors: reference/errors.md
      - lfbd_vae: reference/vae.md
      - Data types: reference/data.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [".", "plugins/lfbd-vae/src"]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true

hooks:
  - docs/hooks/cli_help.py
  - docs/hooks/findings.py
  - docs/hooks/mermaid.py

validation:
  anchors: warn
  unrecognized_links: warn
