import pushplan


def test_every_public_name_imports():
    for name in pushplan.__all__:
        assert getattr(pushplan, name) is not None, name
