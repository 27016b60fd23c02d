# Table of contents (https://jupyterbook.org/en/stable/structure/toc.html).
# Chapters follow the paper's order: model, stability notions, relaxation,
# bang-bang laws, Theorem 1, the numerical example, then the interactive lab.
format: jb-book
root: book/intro
parts:
  - caption: The paper, step by step
    numbered: true
    chapters:
      - file: book/building
      - file: book/stability
      - file: book/relaxation
      - file: book/bangbang
      - file: book/theorem1
      - file: book/example
      - file: book/lab
  - caption: Back matter
    chapters:
      - file: book/summary  # what the paper claims, what we reproduce, why they differ
      - file: book/glossary  # the terms the chapters link with {term}
      - file: book/design  # docs/design.md, the design notes of the repository
      - file: book/references
