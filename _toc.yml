# Table of contents of the rotortfe book (jupyter-book 1.x).  Only these files are built
# (only_build_toc_files: true).  The .ipynb pages are the notebooks papermill executed
# into book/ (`rotortfe book`); their sources are in notebooks/.
format: jb-book
root: book/intro
parts:
  - caption: Using the book
    chapters:
      - file: book/rerun
      - file: book/nomenclature
  - caption: The formulation
    chapters:
      - file: book/flapping_equation
      - file: book/bilinear_formulation
      - file: book/imposed_periodicity
      - file: book/basis_functions
  - caption: The one-degree-of-freedom results
    chapters:
      - file: book/convergence
      - file: book/flapping_stability
  - caption: The flap-lag blade
    chapters:
      - file: book/flap_lag_derivation
      - file: book/flap_lag_response
      - file: book/flap_lag_stability
  - caption: Beyond the paper
    chapters:
      - file: book/beyond_the_paper
  - caption: Reference
    chapters:
      - file: book/equation_index
      - file: book/reproducibility
      - file: book/api
      - file: book/references
