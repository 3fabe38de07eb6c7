# For conda users. The README's commands use venv + pip with requirements.txt (the same pins).
# After `conda env create -f environment.yml && conda activate gan-rl-frozenlake`, register the
# project's Jupyter kernel (what `make venv` does): python -m helpers.run.pipeline --register-kernel
name: gan-rl-frozenlake
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -r requirements.txt
      - -e .
