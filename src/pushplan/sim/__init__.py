"""Scene description: object shapes (`objects`) and the MuJoCo model built from them (`build`)."""
