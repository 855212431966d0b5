site_name: ocpkit
site_description: Optimal control problems by direct transcription, in Python
repo_name: ocpkit
docs_dir: docs
site_dir: build/site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [., examples/plugin-example]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            heading_level: 2
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]

validation:
  nav:
    omitted_files: info
    not_found: warn
  links:
    not_found: warn
    anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Writing and re-solving problems: writing-problems.md
  - Sensitivities: sensitivities.md
  - Model predictive control: mpc.md
  - Concepts: concepts.md
  - Architecture: architecture.md
  - Verification between the nodes: verification.md
  - The quadrotor: quadrotor.md
  - Transcriptions:
      - Overview and measurements: transcriptions.md
      - Legendre-Gauss (LG): methods/lg.md
      - Legendre-Gauss-Radau (LGR): methods/lgr.md
      - Trapezoidal: methods/trapezoidal.md
      - Hermite-Simpson: methods/hermite-simpson.md
      - Multiple shooting: multiple-shooting.md
  - Backends:
      - Overview and measurements: backends.md
      - IPOPT: algorithms/ipopt.md
      - SciPy SLSQP: algorithms/slsqp.md
      - SQP (MUMPS steps): algorithms/sqp.md
      - Pyomo: algorithms/pyomo.md
      - Sequential convex programming: algorithms/scp.md
      - Pyomo and SCP in detail: backend-pyomo-scp.md
  - The paper's method: paper-method.md
  - Multi-phase problems: multi-phase.md
  - Parameter estimation: parameter-estimation.md
  - Data tables: data-tables.md
  - Algebraic states: algebraic-states.md
  - Problem transforms: transforms.md
  - Paper reproduction: paper-reproduction.md
  - Problem library: problems.md
  - Writing a plugin: plugins.md
  - Benchmarks (generated): benchmarks.md
  - FAQ (errors): faq.md
  - Catalogue of bad input: error-catalogue.md
  - Reliability (signals, files, success): reliability.md
  - API reference:
      - Problem: api/problem.md
      - Multi-phase problems: api/multiphase.md
      - solve and the registry: api/solve.md
      - NLP and results: api/nlp.md
      - Solution: api/solution.md
      - Transcriptions: api/transcriptions.md
      - Backends: api/backends.md
      - Plugin checks: api/plugins.md
      - Errors: api/errors.md
