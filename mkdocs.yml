# The docs site: `make docs` builds it into build/site; `make test` builds it with --strict (a warning fails).
site_name: TornadoDrone
site_description: "Land a Crazyflie on a moving, windy platform: batched simulation, TD3 agent, EKF+PID baseline."
docs_dir: docs
site_dir: build/site
strict: true
# The griffe extension the API pages load (not a page of the site).
exclude_docs: |
  _griffe/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy

# A link to a missing page or to a missing heading is a warning, so --strict fails on it.
validation:
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
      # GitHub's heading ids ("The EKF + PID baseline" -> the-ekf--pid-baseline), so a page's links work on both.
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            # Docstrings are Google style (Args:, Returns:, Raises:) with reST-style ``code``. Some name two
            # parameters on one line ("pos, vel: ...") and most leave types to the signature, so griffe's
            # warnings for those are off; a Returns: block is one description, not a list of values.
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
              returns_multiple_items: false
            show_source: false
            # ":func:`x`" and the other Sphinx roles render as the code span `x`.
            extensions:
              - docs/_griffe/sphinx_roles.py:SphinxRoles
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            show_if_no_docstring: false
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true

nav:
  - Home: index.md
  - The command line: cli.md
  - Profiles: profiles.md
  - The world: world.md
  - Controllers: controllers.md
  - The agent: agent.md
  - Evaluation: evaluation.md
  - Sweeps: sweeps.md
  - Flight: flight.md
  - Emulator: emulator.md
  - Examples: examples.md
  - API reference:
      - tornadodrone.env: api/env.md
      - tornadodrone.calibration: api/calibration.md
      - tornadodrone.policy: api/policy.md
      - tornadodrone.ekf: api/ekf.md
      - tornadodrone.evaluation: api/evaluation.md
      - tornadodrone.report: api/report.md
      - tornadodrone.link: api/link.md
      - tornadodrone.profiles: api/profiles.md
      - tornadodrone.runfolder: api/runfolder.md
