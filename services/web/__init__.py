"""`lejon web`: a live view and the controls of one robot or a fleet, in a browser, over the bus."""
