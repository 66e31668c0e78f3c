# Jupyter Book 1.x configuration of the rotortfe book.
# The book is rendered from the notebooks that papermill executed into book/ (committed);
# jupyter-book never executes them itself.  Build: `rotortfe book` (or, once the notebooks
# are in book/, `jupyter-book build . -W -n --keep-going`).
title: "Bilinear time finite elements for rotor blades"
author: "The rotortfe developers"
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns:
  - _build
  - src
  - tests
  - notebooks
  - benchmarks
  - results
  - "**/results"
  - .venv
  - venv
  - .git
  - .ci
  - "**.ipynb_checkpoints"
  - .pytest_cache
  - .hypothesis
  - "**/.pytest_cache"
  - "**/.hypothesis"
  - .benchmarks
  - README.md
  - "*.egg-info"

execute:
  execute_notebooks: "off"

parse:
  myst_enable_extensions:
    - colon_fence
    - dollarmath
    - substitution
  myst_url_schemes: [mailto, http, https]

bibtex_bibfiles:
  - book/references.bib

html:
  favicon: book/_static/favicon.png
  use_edit_page_button: false
  use_repository_button: false
  use_issues_button: false
  use_multitoc_numbering: false
  home_page_in_navbar: true
  baseurl: ""
  extra_footer: "Rendered from the notebooks executed by papermill; readable offline."

launch_buttons:
  notebook_interface: classic
  binderhub_url: ""
  thebe: false

repository:
  url: ""
  branch: main

latex:
  latex_documents:
    targetname: rotortfe.tex

sphinx:
  extra_extensions:
    - sphinx.ext.autodoc
    - sphinx.ext.napoleon
    - sphinx_togglebutton
    - sphinx-mathjax-offline
  local_extensions:
    paper_equations: book/_ext
  config:
    # MathJax is served from _static/mathjax (copied there by sphinx-mathjax-offline): no CDN.
    mathjax_path: mathjax/tex-chtml.js
    # Copied to the root of the HTML: index.html, the landing page (the book's title and a link to
    # the intro; jupyter-book writes its bare redirect only where none exists), and favicon.ico,
    # which a browser asks for at the root.
    html_extra_path: ["book/_extra"]
    # The book's stylesheet (book/_static/rotortfe.css: room for the printed tables); jupyter-book
    # adds only a _static folder at the root by itself.
    html_static_path: ["book/_static"]
    html_css_files: ["rotortfe.css"]
    # (tables as labelled cards on a phone: the script labels the cells, the stylesheet lays them out)
    html_js_files: ["rotortfe.js"]
    # Equation numbers are the paper's: a label eqNN is shown as (NN) (book/_ext/paper_equations.py).
    math_numfig: false
    numfig: true
    nitpicky: true
    # Types in numpydoc docstrings ("ndarray, shape (NT, NS*ND)") are prose: with no
    # intersphinx (no network) they can never resolve, so unresolved py:class targets are
    # not errors.  Every other reference (documents, equations, citations, functions) is.
    # Targets outside the package (scipy, numpy: no intersphinx) and private helpers
    # (never documented) are not errors either.
    nitpick_ignore_regex:
      - [py:class, ".*"]
      - ["py:.*", "(scipy|numpy|matplotlib|sympy)(\\..*)?"]
      - ["py:.*", "(.*\\.)?_[a-z].*"]
    bibtex_reference_style: label
    bibtex_default_style: paper
    autodoc_typehints: none
    autodoc_member_order: bysource
    napoleon_numpy_docstring: true
    napoleon_google_docstring: false
    napoleon_use_param: false
    napoleon_use_rtype: false
    napoleon_use_ivar: true
    napoleon_custom_sections:
      - [Extra attributes, Attributes]
    html_show_sourcelink: false
    # (this dict replaces the one jupyter-book builds from the html: block above, so the options
    # of that block that live in it are repeated here: without them the footer text and the
    # intro's entry in the navigation were silently lost)
    # the light/dark mode of a first visit (a template variable of pydata-sphinx-theme, not a theme
    # option): without it the page set an empty mode and logged "Got invalid theme mode" to the console
    html_context:
      default_mode: auto
    html_theme_options:
      use_download_button: false
      use_fullscreen_button: false
      use_repository_button: false
      use_issues_button: false
      use_edit_page_button: false
      home_page_in_toc: true
      extra_footer: "<p>Rendered from the notebooks executed by papermill; readable offline.</p>"
