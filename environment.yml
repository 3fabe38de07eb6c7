# For conda users. The README's commands use venv + pip with requirements.txt (the same pins).
name: gan-rl-frozenlake
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -r requirements.txt
      - -e .
