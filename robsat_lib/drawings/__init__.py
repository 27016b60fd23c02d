"""Teaching pictures drawn with matplotlib: one module per picture (the building, the loop, the saturation).

Each module draws one labelled figure for the book from the model's own data, so a picture
never disagrees with the numbers beside it. Import the function from its module, e.g.
``from robsat_lib.drawings.building import draw_building``.
"""
