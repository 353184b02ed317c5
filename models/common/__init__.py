"""Pieces shared by every model: the model definition and symbolic linear algebra."""
